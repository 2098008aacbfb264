//! Nelder–Mead minimization (the seed used MATLAB's `fminsearch`, §19.2), for the swing profile's
//! few knots. Written here rather than taken from a crate: it is forty lines, allocation-free per
//! iteration, deterministic, and takes any `FnMut` cost (a simulated walk, a closed form), which
//! keeps this crate independent of the simulator.

/// Settings: the standard coefficients (reflection 1, expansion 2, contraction ½, shrink ½).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NelderMead {
    /// Edge of the initial simplex along each axis (absolute).
    pub initial_step: f64,
    /// Stop when the simplex's cost spread falls below this.
    pub f_tol: f64,
    /// Stop when the simplex's largest extent falls below this.
    pub x_tol: f64,
    /// Stop after this many cost evaluations.
    pub max_evals: usize,
}

impl Default for NelderMead {
    fn default() -> Self {
        Self {
            initial_step: 0.005,
            f_tol: 1e-10,
            x_tol: 1e-8,
            max_evals: 2000,
        }
    }
}

/// The result.
#[derive(Debug, Clone, PartialEq)]
pub struct Minimum {
    pub x: Vec<f64>,
    pub f: f64,
    pub evals: usize,
    pub iterations: usize,
}

impl NelderMead {
    /// Minimize `f` from `x0`. A non-finite cost counts as +∞ (the point is rejected).
    pub fn minimize(&self, mut f: impl FnMut(&[f64]) -> f64, x0: &[f64]) -> Minimum {
        self.minimize_batch(
            |xs: &[Vec<f64>], out: &mut Vec<f64>| out.extend(xs.iter().map(|x| f(x))),
            x0,
            1,
        )
    }

    /// Minimize with a cost that evaluates several points at once (in parallel, say): the
    /// initial simplex and a shrink are one batch each, and each iteration evaluates
    /// `speculate` of its candidate points together — 1: the reflection, then what it calls
    /// for (the sequential method); 2: reflection and expansion; 4: those and both
    /// contractions. The steps taken are the sequential method's whatever `speculate` is, so
    /// the result is the same; only the number of evaluations (and the wall time) differ.
    /// `f` appends one cost per point to `out`; a non-finite cost counts as +∞.
    pub fn minimize_batch(
        &self,
        mut f: impl FnMut(&[Vec<f64>], &mut Vec<f64>),
        x0: &[f64],
        speculate: usize,
    ) -> Minimum {
        let n = x0.len();
        let mut evals = 0;
        let mut out = Vec::with_capacity(n + 1);
        let mut batch = |xs: &[Vec<f64>], evals: &mut usize, out: &mut Vec<f64>| {
            out.clear();
            f(xs, out);
            out.resize(xs.len(), f64::INFINITY);
            for v in out.iter_mut() {
                if !v.is_finite() {
                    *v = f64::INFINITY;
                }
            }
            *evals += xs.len();
        };
        let mut simplex: Vec<Vec<f64>> = (0..=n)
            .map(|i| {
                let mut x = x0.to_vec();
                if i > 0 {
                    x[i - 1] += self.initial_step;
                }
                x
            })
            .collect();
        batch(&simplex, &mut evals, &mut out);
        let mut fs = out.clone();
        let mut centroid = vec![0.0; n];
        // Reflection, expansion, outside and inside contraction.
        let mut cand = vec![vec![0.0; n]; 4];
        let mut iterations = 0;
        while evals < self.max_evals {
            // Order best to worst.
            let mut order: Vec<usize> = (0..=n).collect();
            order.sort_by(|&a, &b| fs[a].total_cmp(&fs[b]));
            simplex = order.iter().map(|&i| simplex[i].clone()).collect();
            fs = order.iter().map(|&i| fs[i]).collect();
            let spread = fs[n] - fs[0];
            let extent = simplex[1..]
                .iter()
                .flat_map(|x| x.iter().zip(&simplex[0]).map(|(a, b)| (a - b).abs()))
                .fold(0.0, f64::max);
            if (spread.is_finite() && spread <= self.f_tol) && extent <= self.x_tol.max(0.0)
                || extent <= self.x_tol
            {
                break;
            }
            iterations += 1;
            for (k, c) in centroid.iter_mut().enumerate() {
                *c = simplex[..n].iter().map(|x| x[k]).sum::<f64>() / n as f64;
            }
            for (x, t) in cand.iter_mut().zip([-1.0, -2.0, -0.5, 0.5]) {
                for k in 0..n {
                    x[k] = centroid[k] + t * (simplex[n][k] - centroid[k]);
                }
            }
            let mut known = [None; 4];
            let first = speculate.clamp(1, 4);
            batch(&cand[..first], &mut evals, &mut out);
            for (k, v) in out.iter().enumerate() {
                known[k] = Some(*v);
            }
            let mut value = |i: usize, evals: &mut usize| match known[i] {
                Some(v) => v,
                None => {
                    batch(&cand[i..=i], evals, &mut out);
                    known[i] = Some(out[0]);
                    out[0]
                }
            };
            let fr = value(0, &mut evals);
            let accept = if fr < fs[0] {
                let fe = value(1, &mut evals);
                Some(if fe < fr { (1, fe) } else { (0, fr) })
            } else if fr < fs[n - 1] {
                Some((0, fr))
            } else {
                // Contract: outside if the reflection improved on the worst, else inside.
                let i = if fr < fs[n] { 2 } else { 3 };
                let fc = value(i, &mut evals);
                (fc < fs[n].min(fr)).then_some((i, fc))
            };
            match accept {
                Some((i, fx)) => {
                    simplex[n].clone_from(&cand[i]);
                    fs[n] = fx;
                }
                None => {
                    // Shrink towards the best.
                    let (best, rest) = simplex.split_at_mut(1);
                    for x in rest.iter_mut() {
                        for (xk, bk) in x.iter_mut().zip(&best[0]) {
                            *xk = bk + 0.5 * (*xk - bk);
                        }
                    }
                    batch(&simplex[1..], &mut evals, &mut out);
                    fs[1..].copy_from_slice(&out);
                }
            }
        }
        let best = (0..=n)
            .min_by(|&a, &b| fs[a].total_cmp(&fs[b]))
            .unwrap_or(0);
        Minimum {
            x: simplex[best].clone(),
            f: fs[best],
            evals,
            iterations,
        }
    }
}
