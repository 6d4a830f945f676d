//! The non-zero pattern of a general row, and the dot products, axpys and rank-one
//! updates that run on it.

use nalgebra::{SMatrix, SVector};

/// The non-zero entries of one general row (indices into its `cx` and `cu`), found at
/// the start of every solve: the MPC's node rows touch two or three of 14 states, and
/// their Σ (λ/t) c cᵀ terms cost a few multiply–adds instead of 250.
#[derive(Debug, Clone, Copy)]
pub(super) struct RowPattern<const NX: usize, const NU: usize> {
    x: [u8; NX],
    nx: u8,
    u: [u8; NU],
    nu: u8,
    /// More than half the entries are non-zero: the dense (vectorised) loops are
    /// faster than the indexed ones (the push-force rows).
    dense: bool,
}

impl<const NX: usize, const NU: usize> RowPattern<NX, NU> {
    pub(super) const EMPTY: Self = Self {
        x: [0; NX],
        nx: 0,
        u: [0; NU],
        nu: 0,
        dense: false,
    };

    pub(super) fn of(cx: &SVector<f64, NX>, cu: &SVector<f64, NU>, with_u: bool) -> Self {
        let mut p = Self::EMPTY;
        for (j, &v) in cx.iter().enumerate() {
            if v != 0.0 {
                p.x[p.nx as usize] = j as u8;
                p.nx += 1;
            }
        }
        if with_u {
            for (j, &v) in cu.iter().enumerate() {
                if v != 0.0 {
                    p.u[p.nu as usize] = j as u8;
                    p.nu += 1;
                }
            }
        }
        p.dense = 2 * (p.nx as usize + p.nu as usize) > NX + NU;
        p
    }

    fn xs(&self) -> &[u8] {
        &self.x[..self.nx as usize]
    }

    fn us(&self) -> &[u8] {
        &self.u[..self.nu as usize]
    }

    /// cx · x and cu · u over the non-zeros (no cu at the last stage).
    #[inline(always)]
    pub(super) fn dot(
        &self,
        cx: &SVector<f64, NX>,
        x: &SVector<f64, NX>,
        cu: &SVector<f64, NU>,
        u: &SVector<f64, NU>,
    ) -> f64 {
        if self.dense {
            return cx.dot(x) + cu.dot(u);
        }
        let mut g = 0.0;
        for &j in self.xs() {
            g += cx[j as usize] * x[j as usize];
        }
        for &j in self.us() {
            g += cu[j as usize] * u[j as usize];
        }
        g
    }

    /// ox += w cx over the non-zeros.
    #[inline(always)]
    pub(super) fn axpy_x(&self, w: f64, cx: &SVector<f64, NX>, ox: &mut SVector<f64, NX>) {
        if self.dense {
            ox.axpy(w, cx, 1.0);
            return;
        }
        for &j in self.xs() {
            ox[j as usize] += cx[j as usize] * w;
        }
    }

    /// ou += w cu over the non-zeros.
    #[inline(always)]
    pub(super) fn axpy_u(&self, w: f64, cu: &SVector<f64, NU>, ou: &mut SVector<f64, NU>) {
        if self.dense {
            ou.axpy(w, cu, 1.0);
            return;
        }
        for &j in self.us() {
            ou[j as usize] += cu[j as usize] * w;
        }
    }

    /// q += w cx cxᵀ, s += w cu cxᵀ, r += w cu cuᵀ over the non-zeros (the row's
    /// barrier term in the Newton system's stage blocks).
    #[inline(always)]
    pub(super) fn rank_one(
        &self,
        w: f64,
        cx: &SVector<f64, NX>,
        cu: &SVector<f64, NU>,
        q: &mut SMatrix<f64, NX, NX>,
        s: &mut SMatrix<f64, NU, NX>,
        r: &mut SMatrix<f64, NU, NU>,
    ) {
        if self.dense {
            q.ger(w, cx, cx, 1.0);
            s.ger(w, cu, cx, 1.0);
            r.ger(w, cu, cu, 1.0);
            return;
        }
        for &a in self.xs() {
            let wa = w * cx[a as usize];
            for &b in self.xs() {
                q[(a as usize, b as usize)] += wa * cx[b as usize];
            }
        }
        for &a in self.us() {
            let wa = w * cu[a as usize];
            for &b in self.xs() {
                s[(a as usize, b as usize)] += wa * cx[b as usize];
            }
            for &b in self.us() {
                r[(a as usize, b as usize)] += wa * cu[b as usize];
            }
        }
    }
}
