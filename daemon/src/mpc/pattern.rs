//! A fixed sparsity pattern recorded once and refilled in place.
//!
//! The QP's matrices are assembled by one function that emits `(row, col, value)`
//! entries in a data-independent order. At start-up it runs against a
//! [`Recorder`], which notes the positions and builds the CSC pattern; every cycle it
//! runs against a [`Filler`], which adds each value into the slot recorded for the
//! same call. One assembly routine for both is what keeps the pattern and the values
//! from ever disagreeing, and the filler neither allocates nor searches.

use clarabel::algebra::CscMatrix;

/// Receives the entries of one matrix assembly.
pub trait Sink {
    /// Adds `value` at (`row`, `col`). Every call must happen whatever the data (zeros
    /// included), so that the sequence of calls is the same every time.
    fn put(&mut self, row: usize, col: usize, value: f64);
}

/// Records the positions of an assembly (start-up only: it allocates).
#[derive(Debug, Default)]
pub struct Recorder {
    entries: Vec<(usize, usize, f64)>,
    upper: bool,
}

impl Recorder {
    /// A recorder; with `upper` every entry below the diagonal is mirrored above it
    /// (Clarabel takes the upper triangle of P).
    pub fn new(upper: bool) -> Self {
        Self {
            entries: Vec::new(),
            upper,
        }
    }

    /// The CSC matrix (`m` × `n`) holding the recorded values (duplicates summed) and
    /// the slot of every `put`, in call order.
    pub fn finish(self, m: usize, n: usize) -> (CscMatrix<f64>, Vec<usize>) {
        let mut order: Vec<usize> = (0..self.entries.len()).collect();
        // column-major, then row: the CSC order; the stable sort keeps call order
        // among duplicates, which only matters for bit-identical sums.
        order.sort_by_key(|&i| (self.entries[i].1, self.entries[i].0));
        let mut colptr = vec![0usize; n + 1];
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        let mut slot = vec![0usize; self.entries.len()];
        let mut last: Option<(usize, usize)> = None;
        for &i in &order {
            let (r, c, v) = self.entries[i];
            if last != Some((r, c)) {
                rowval.push(r);
                nzval.push(0.0);
                colptr[c + 1] += 1;
                last = Some((r, c));
            }
            let k = nzval.len() - 1;
            nzval[k] += v;
            slot[i] = k;
        }
        for c in 0..n {
            colptr[c + 1] += colptr[c];
        }
        (CscMatrix::new(m, n, colptr, rowval, nzval), slot)
    }
}

impl Sink for Recorder {
    fn put(&mut self, row: usize, col: usize, value: f64) {
        let (r, c) = if self.upper && row > col {
            (col, row)
        } else {
            (row, col)
        };
        self.entries.push((r, c, value));
    }
}

/// Writes an assembly's values into a pre-sized value array through the recorded slots.
#[derive(Debug)]
pub struct Filler<'a> {
    slots: &'a [usize],
    values: &'a mut [f64],
    cursor: usize,
}

impl<'a> Filler<'a> {
    /// Zeroes `values` and starts at the first slot.
    pub fn new(slots: &'a [usize], values: &'a mut [f64]) -> Self {
        values.fill(0.0);
        Self {
            slots,
            values,
            cursor: 0,
        }
    }

    /// Number of entries written, to check against the recorded count.
    pub fn count(&self) -> usize {
        self.cursor
    }
}

impl Sink for Filler<'_> {
    #[inline]
    fn put(&mut self, _row: usize, _col: usize, value: f64) {
        self.values[self.slots[self.cursor]] += value;
        self.cursor += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assemble(s: &mut impl Sink, a: f64) {
        s.put(0, 0, a);
        s.put(1, 0, 2.0);
        s.put(0, 1, 3.0);
        s.put(1, 0, a); // duplicate: summed
        s.put(1, 1, 0.0); // structural zero kept
    }

    #[test]
    fn recorded_pattern_and_refill_agree() {
        let mut r = Recorder::new(false);
        assemble(&mut r, 1.0);
        let (m, slots) = r.finish(2, 2);
        assert_eq!(m.colptr, vec![0, 2, 4]);
        assert_eq!(m.rowval, vec![0, 1, 0, 1]);
        assert_eq!(m.nzval, vec![1.0, 3.0, 3.0, 0.0]);
        let mut vals = vec![9.0; 4];
        let mut f = Filler::new(&slots, &mut vals);
        assemble(&mut f, 5.0);
        assert_eq!(f.count(), 5);
        assert_eq!(vals, vec![5.0, 7.0, 3.0, 0.0]);
    }

    #[test]
    fn upper_recorder_mirrors_lower_entries() {
        let mut r = Recorder::new(true);
        assemble(&mut r, 1.0);
        let (m, _) = r.finish(2, 2);
        // (1,0) entries moved to (0,1) and summed with the (0,1) entry
        assert_eq!(m.colptr, vec![0, 1, 3]);
        assert_eq!(m.rowval, vec![0, 0, 1]);
        assert_eq!(m.nzval, vec![1.0, 6.0, 0.0]);
    }
}
