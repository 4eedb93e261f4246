//! A tolerant, allocation-free walk over one RSI XML datagram.
//!
//! The bytes are tokenised by `xmlparser` (a zero-allocation pull tokenizer). The walk checks the
//! root element's name, ignores its attributes (`Type` or `TYPE`), tracks nesting, and reports to a
//! [`Visitor`] only what matters to RSI: the direct children of the root, their attributes, and
//! their text. Whitespace, element order, comments and unknown elements (nested or not) are
//! accepted. The `<Rob>` and `<Sen>` codecs are both built on it.

use super::codec::RsiCodecError;
use xmlparser::{ElementEnd, Token, Tokenizer};

/// Deepest nesting accepted (RSI messages are two levels deep; user elements may add a few).
const MAX_DEPTH: u32 = 16;

/// Receives the parts of a datagram the codec cares about. `Slot` identifies a known child.
pub(crate) trait Visitor {
    /// A direct child of the root begins; returns its slot, or `None` to ignore it.
    fn child(&mut self, name: &str) -> Option<usize>;
    /// An attribute of a known child.
    fn attribute(&mut self, slot: usize, name: &str, value: &str) -> Result<(), RsiCodecError>;
    /// The start tag of a known child is complete (all its attributes were reported).
    fn child_attributes_done(&mut self, slot: usize) -> Result<(), RsiCodecError>;
    /// Text directly inside a known child (may be called more than once around comments).
    fn text(&mut self, slot: usize, text: &str) -> Result<(), RsiCodecError>;
}

/// Walks `bytes`, which must be one XML document whose root element is `root`.
pub(crate) fn walk(
    bytes: &[u8],
    root: &str,
    visitor: &mut impl Visitor,
) -> Result<(), RsiCodecError> {
    let text = std::str::from_utf8(bytes).map_err(|e| RsiCodecError::NotUtf8 {
        offset: e.valid_up_to(),
    })?;
    let mut depth: u32 = 0;
    let mut saw_root = false;
    let mut closed_root = false;
    // The known child whose start tag is being read, and the one whose content we are inside.
    let mut opening: Option<usize> = None;
    let mut inside: Option<usize> = None;
    for token in Tokenizer::from(text) {
        let token = token.map_err(|e| RsiCodecError::Xml {
            offset: e.pos().col as usize,
        })?;
        match token {
            Token::ElementStart { local, .. } => {
                if closed_root {
                    return Err(RsiCodecError::Xml {
                        offset: local.start(),
                    });
                }
                opening = None;
                match depth {
                    0 if local.as_str() == root => saw_root = true,
                    0 => {
                        return Err(RsiCodecError::WrongRoot {
                            expected: root_name(root),
                        });
                    }
                    1 => opening = visitor.child(local.as_str()),
                    _ => {}
                }
            }
            Token::Attribute { local, value, .. } => {
                if let Some(slot) = opening {
                    visitor.attribute(slot, local.as_str(), value.as_str())?;
                }
            }
            Token::ElementEnd { end, .. } => match end {
                ElementEnd::Open => {
                    depth += 1;
                    if depth > MAX_DEPTH {
                        return Err(RsiCodecError::TooDeep { max: MAX_DEPTH });
                    }
                    inside = if depth == 2 { opening } else { None };
                    if let Some(slot) = opening.take() {
                        visitor.child_attributes_done(slot)?;
                    }
                }
                ElementEnd::Empty => {
                    if let Some(slot) = opening.take() {
                        visitor.child_attributes_done(slot)?;
                    }
                    if depth == 0 {
                        closed_root = true;
                    }
                }
                ElementEnd::Close(..) => {
                    depth = depth.saturating_sub(1);
                    inside = None;
                    if depth == 0 {
                        closed_root = true;
                    }
                }
            },
            Token::Text { text } => {
                if let (Some(slot), 2) = (inside, depth) {
                    visitor.text(slot, text.as_str())?;
                }
            }
            _ => {}
        }
    }
    if !saw_root {
        return Err(RsiCodecError::WrongRoot {
            expected: root_name(root),
        });
    }
    if !closed_root {
        return Err(RsiCodecError::Truncated);
    }
    Ok(())
}

fn root_name(root: &str) -> &'static str {
    if root == "Sen" { "Sen" } else { "Rob" }
}
