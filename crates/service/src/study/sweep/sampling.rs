//! The variants of a study: points in its parameter space.
//!
//! - **grid**: every combination of the parameters' levels (`values`, or `steps` evenly spaced
//!   levels from `min` to `max`, both included); the first parameter varies slowest.
//! - **lhs** (Latin hypercube): `n` points; each parameter's range is cut into `n` equal strata
//!   and every stratum holds exactly one point, at a random place in it, the strata of the
//!   parameters paired by independent random permutations (ChaCha8 from `seed`: the same
//!   points on every machine).
//! - **sobol**: the first `n` points of an Owen-scrambled Sobol sequence (`sobol_burley`,
//!   scrambled by `seed`), low-discrepancy in every projection.
//!
//! A parameter given as `values` is sampled by lhs and sobol as discrete levels: the unit
//! coordinate `u` picks level `⌊u·len⌋`. Continuous values are rounded to a millionth of the
//! parameter's range (decimal digits), so tables and labels read cleanly and a study gives the
//! same values wherever it runs.

use drivelab_io::study_file::{Method, Parameter, Study};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};

/// One value per parameter, per variant.
pub fn variants(study: &Study) -> Vec<Vec<f64>> {
    let ps = &study.parameters;
    match study.sampling.method {
        Method::Grid => {
            let levels: Vec<Vec<f64>> = ps.iter().map(grid_levels).collect();
            let mut out = vec![Vec::with_capacity(ps.len())];
            for l in &levels {
                out = out
                    .into_iter()
                    .flat_map(|head| {
                        l.iter().map(move |&x| {
                            let mut v = head.clone();
                            v.push(x);
                            v
                        })
                    })
                    .collect();
            }
            out
        }
        Method::Lhs => {
            let n = study.sampling.samples.unwrap_or(1);
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(u64::from(study.sampling.seed));
            let mut cols: Vec<Vec<f64>> = Vec::with_capacity(ps.len());
            for p in ps {
                let mut strata: Vec<usize> = (0..n).collect();
                strata.shuffle(&mut rng);
                cols.push(
                    strata
                        .iter()
                        .map(|&k| at(p, (k as f64 + rng.gen::<f64>()) / n as f64))
                        .collect(),
                );
            }
            (0..n)
                .map(|i| cols.iter().map(|c| c[i]).collect())
                .collect()
        }
        Method::Sobol => {
            let n = study.sampling.samples.unwrap_or(1);
            let seed = study.sampling.seed;
            (0..n)
                .map(|i| {
                    ps.iter()
                        .enumerate()
                        .map(|(d, p)| {
                            // Beyond the crate's 256 dimensions, another seed gives an
                            // independent sequence.
                            let u = sobol_burley::sample(
                                i as u32,
                                (d % sobol_burley::NUM_DIMENSIONS as usize) as u32,
                                seed.wrapping_add(
                                    (d / sobol_burley::NUM_DIMENSIONS as usize) as u32,
                                ),
                            );
                            at(p, f64::from(u))
                        })
                        .collect()
                })
                .collect()
        }
    }
}

fn grid_levels(p: &Parameter) -> Vec<f64> {
    match (&p.values, p.min, p.max, p.steps) {
        (Some(v), ..) => v.clone(),
        (None, Some(lo), Some(hi), Some(n)) if n >= 2 => (0..n)
            .map(|k| round_to_range(lo + (hi - lo) * k as f64 / (n - 1) as f64, hi - lo))
            .collect(),
        _ => Vec::new(),
    }
}

/// The parameter's value at unit coordinate `u` ∈ [0, 1).
fn at(p: &Parameter, u: f64) -> f64 {
    match (&p.values, p.min, p.max) {
        (Some(v), ..) if !v.is_empty() => v[((u * v.len() as f64) as usize).min(v.len() - 1)],
        (_, Some(lo), Some(hi)) => round_to_range(lo + (hi - lo) * u, hi - lo).clamp(lo, hi),
        _ => f64::NAN,
    }
}

/// `x` rounded to the decimal digit of a millionth of `width` (a range of 1.5 keeps 6
/// decimals, one of 5000 keeps 3).
fn round_to_range(x: f64, width: f64) -> f64 {
    if !(x.is_finite() && width > 0.0) {
        return x;
    }
    let decimals = (6 - width.log10().floor() as i32).clamp(0, 300) as usize;
    format!("{x:.decimals$}").parse().unwrap_or(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use drivelab_io::study_file::{ParamOp, Sampling};
    use proptest::prelude::*;

    fn study(method: Method, samples: Option<usize>, ps: Vec<Parameter>) -> Study {
        Study {
            name: "t".into(),
            run: Default::default(),
            set: Vec::new(),
            record_hz: None,
            sampling: Sampling {
                method,
                samples,
                seed: 3,
            },
            parameters: ps,
            metrics: Vec::new(),
        }
    }
    fn range(lo: f64, hi: f64, steps: Option<usize>) -> Parameter {
        Parameter {
            path: "a".into(),
            op: ParamOp::Set,
            values: None,
            min: Some(lo),
            max: Some(hi),
            steps,
        }
    }

    #[test]
    fn a_grid_is_every_combination_first_parameter_slowest() {
        let mut p2 = range(0.0, 1.0, Some(3));
        p2.path = "b".into();
        let v = variants(&study(
            Method::Grid,
            None,
            vec![
                Parameter {
                    values: Some(vec![10.0, 20.0]),
                    min: None,
                    max: None,
                    ..range(0.0, 1.0, None)
                },
                p2,
            ],
        ));
        assert_eq!(
            v,
            vec![
                vec![10.0, 0.0],
                vec![10.0, 0.5],
                vec![10.0, 1.0],
                vec![20.0, 0.0],
                vec![20.0, 0.5],
                vec![20.0, 1.0]
            ]
        );
    }

    proptest! {
        /// Latin hypercube: every parameter has exactly one point in each of the n strata.
        #[test]
        fn lhs_puts_one_point_in_every_stratum(n in 1usize..60, dims in 1usize..5, lo in -1e3f64..1e3, w in 1e-2f64..1e3) {
            let ps = (0..dims).map(|_| range(lo, lo + w, None)).collect();
            let v = variants(&study(Method::Lhs, Some(n), ps));
            prop_assert_eq!(v.len(), n);
            for d in 0..dims {
                let mut hit = vec![0; n];
                for p in &v {
                    let u = (p[d] - lo) / w;
                    prop_assert!((0.0..=1.0).contains(&u));
                    // The rounding (≤ 1e-6 of the range) may put a point on a stratum's
                    // edge: such a point is not counted.
                    let x = u * n as f64;
                    if (x - x.round()).abs() < 1e-5 * n as f64 {
                        continue;
                    }
                    let k = (x.floor() as usize).min(n - 1);
                    hit[k] += 1;
                    prop_assert!(hit[k] <= 1, "two points in stratum {} of {}", k, n);
                }
            }
        }

        /// Sobol points lie in the bounds, and the same study gives the same points.
        #[test]
        fn sobol_points_are_in_bounds_and_reproducible(n in 1usize..200, lo in -1e3f64..1e3, w in 1e-2f64..1e3) {
            let s = study(Method::Sobol, Some(n), vec![range(lo, lo + w, None), range(0.0, 1.0, None)]);
            let v = variants(&s);
            prop_assert_eq!(v.len(), n);
            prop_assert!(v.iter().all(|p| p[0] >= lo && p[0] <= lo + w && (0.0..=1.0).contains(&p[1])));
            prop_assert_eq!(v, variants(&s));
        }
    }

    /// Sobol fills the unit square evenly: with 64 points, each of the 16 cells of a 4×4 grid
    /// holds exactly 4 (a (0, m, 2)-net property the scrambling keeps).
    #[test]
    fn sobol_is_evenly_spread() {
        let v = variants(&study(
            Method::Sobol,
            Some(64),
            vec![range(0.0, 1.0, None), range(0.0, 1.0, None)],
        ));
        let mut cells = [0; 16];
        for p in &v {
            let (i, j) = ((p[0] * 4.0) as usize, (p[1] * 4.0) as usize);
            cells[i.min(3) * 4 + j.min(3)] += 1;
        }
        assert!(cells.iter().all(|&c| c == 4), "{cells:?}");
    }
}
