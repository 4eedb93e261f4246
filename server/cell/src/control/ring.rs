//! A fixed ring of the last `N` values of a cycle (no allocation): the commanded motion kept
//! for the inertial compensation's delay, the unload's recent payload forces.

/// The last `N` values pushed, newest last.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Ring<T, const N: usize> {
    entries: [T; N],
    next: usize,
    len: usize,
}

impl<T: Copy + Default, const N: usize> Default for Ring<T, N> {
    fn default() -> Self {
        Self {
            entries: [T::default(); N],
            next: 0,
            len: 0,
        }
    }
}

impl<T: Copy, const N: usize> Ring<T, N> {
    pub(crate) fn push(&mut self, value: T) {
        self.entries[self.next] = value;
        self.next = (self.next + 1) % N;
        self.len = (self.len + 1).min(N);
    }

    /// The entry pushed `delay` cycles before the newest (0: the newest; at most `N - 1` back,
    /// the default value where nothing was pushed yet).
    pub(crate) fn delayed(&self, delay: usize) -> T {
        let back = delay.min(N - 1) + 1;
        self.entries[(self.next + N - back) % N]
    }

    /// The oldest entry kept, if any was pushed.
    pub(crate) fn oldest(&self) -> Option<T> {
        (self.len > 0).then(|| self.delayed(self.len - 1))
    }
}

#[cfg(test)]
mod tests {
    use super::Ring;

    #[test]
    fn keeps_the_last_n_values_newest_last() {
        let mut ring = Ring::<u32, 3>::default();
        assert_eq!(ring.oldest(), None);
        assert_eq!(ring.delayed(0), 0);
        ring.push(1);
        ring.push(2);
        assert_eq!(
            (ring.delayed(0), ring.delayed(1), ring.oldest()),
            (2, 1, Some(1))
        );
        ring.push(3);
        ring.push(4);
        assert_eq!(
            (ring.delayed(0), ring.delayed(2), ring.oldest()),
            (4, 2, Some(2))
        );
        assert_eq!(ring.delayed(9), 2);
    }
}
