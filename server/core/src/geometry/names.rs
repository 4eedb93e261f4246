//! A short shape name that is `Copy` (so a refusal naming a shape pair never allocates).

use std::fmt;

/// Bytes a [`ShapeName`] keeps; longer names are cut at a character boundary.
const CAPACITY: usize = 32;

/// A shape's name, at most 32 bytes of UTF-8.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct ShapeName {
    bytes: [u8; CAPACITY],
    len: u8,
}

impl ShapeName {
    /// The name, cut to 32 bytes at a character boundary.
    pub fn new(name: &str) -> Self {
        let mut end = name.len().min(CAPACITY);
        while !name.is_char_boundary(end) {
            end -= 1;
        }
        let mut bytes = [0; CAPACITY];
        bytes[..end].copy_from_slice(&name.as_bytes()[..end]);
        Self {
            bytes,
            len: end as u8,
        }
    }

    /// The name.
    pub fn as_str(&self) -> &str {
        std::str::from_utf8(&self.bytes[..self.len as usize]).unwrap_or("")
    }
}

impl fmt::Debug for ShapeName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self.as_str(), f)
    }
}

impl fmt::Display for ShapeName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl Default for ShapeName {
    fn default() -> Self {
        Self::new("")
    }
}

#[cfg(feature = "serde")]
impl serde::Serialize for ShapeName {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

#[cfg(feature = "serde")]
impl<'de> serde::Deserialize<'de> for ShapeName {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = <std::borrow::Cow<'de, str>>::deserialize(d)?;
        Ok(Self::new(&name))
    }
}
