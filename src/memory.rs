//! What a model holds on the heap, array by array ([`crate::model::Model::heap_parts`], printed by
//! `epi-bench --only memory`): each array's capacity times its element's size, so the sum is what the
//! model itself keeps allocated between steps (the allocator's own overhead and the transients of a
//! step are not in it; the resident memory `epi-bench --only scale` prints includes them).

/// A list of `(array, bytes)`.
#[derive(Clone, Debug, Default)]
pub struct HeapParts {
    prefix: String,
    /// Each array's name (its owner's path) and bytes.
    pub parts: Vec<(String, usize)>,
}

impl HeapParts {
    /// Records `v`'s allocation as `name`.
    pub(crate) fn vec<T>(&mut self, name: &str, v: &Vec<T>) {
        self.bytes(name, v.capacity() * std::mem::size_of::<T>());
    }

    /// Records `bytes` as `name`.
    pub(crate) fn bytes(&mut self, name: &str, bytes: usize) {
        self.parts.push((format!("{}{}", self.prefix, name), bytes));
    }

    /// Runs `f` with `name.` before every name it records.
    pub(crate) fn within(&mut self, name: &str, f: impl FnOnce(&mut HeapParts)) {
        let outer = self.prefix.len();
        self.prefix.push_str(name);
        self.prefix.push('.');
        f(self);
        self.prefix.truncate(outer);
    }

    /// The sum of the parts.
    pub fn total(&self) -> usize {
        self.parts.iter().map(|p| p.1).sum()
    }
}

/// Before a push onto `v`: when it is full, room for `v.len() / div + min` more. The large lists grow
/// by a fraction this way, not by `Vec`'s doubling, which can leave up to half of a list's room unused
/// (a large block grows in place: `mremap`). Lists kept in lockstep (the same length and the same
/// calls) keep the same room.
#[inline]
pub(crate) fn grow_if_full<T>(v: &mut Vec<T>, div: usize, min: usize) {
    if v.len() == v.capacity() {
        v.reserve_exact(v.len() / div + min);
    }
}

/// Before `v` is resized to `len`: when its room is short of `len`, room for `len` and `len / div`
/// more (not `resize`'s doubling).
#[inline]
pub(crate) fn room_for<T>(v: &mut Vec<T>, len: usize, div: usize) {
    if v.capacity() < len {
        v.reserve_exact(len - v.len() + len / div);
    }
}
