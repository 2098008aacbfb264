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
        let n = x0.len();
        let mut evals = 0;
        let mut cost = |x: &[f64], evals: &mut usize| {
            *evals += 1;
            let v = f(x);
            if v.is_finite() { v } else { f64::INFINITY }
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
        let mut fs: Vec<f64> = simplex.iter().map(|x| cost(x, &mut evals)).collect();
        let (mut centroid, mut xr, mut xe, mut xc) =
            (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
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
            let along = |t: f64, out: &mut Vec<f64>, worst: &[f64], centroid: &[f64]| {
                for k in 0..n {
                    out[k] = centroid[k] + t * (worst[k] - centroid[k]);
                }
            };
            along(-1.0, &mut xr, &simplex[n], &centroid);
            let fr = cost(&xr, &mut evals);
            if fr < fs[0] {
                along(-2.0, &mut xe, &simplex[n], &centroid);
                let fe = cost(&xe, &mut evals);
                if fe < fr {
                    simplex[n].clone_from(&xe);
                    fs[n] = fe;
                } else {
                    simplex[n].clone_from(&xr);
                    fs[n] = fr;
                }
            } else if fr < fs[n - 1] {
                simplex[n].clone_from(&xr);
                fs[n] = fr;
            } else {
                // Contract: outside if the reflection improved on the worst, else inside.
                let t = if fr < fs[n] { -0.5 } else { 0.5 };
                along(t, &mut xc, &simplex[n], &centroid);
                let fc = cost(&xc, &mut evals);
                if fc < fs[n].min(fr) {
                    simplex[n].clone_from(&xc);
                    fs[n] = fc;
                } else {
                    // Shrink towards the best.
                    let (best, rest) = simplex.split_at_mut(1);
                    for (x, fx) in rest.iter_mut().zip(&mut fs[1..]) {
                        for (xk, bk) in x.iter_mut().zip(&best[0]) {
                            *xk = bk + 0.5 * (*xk - bk);
                        }
                        *fx = cost(x, &mut evals);
                    }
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
