//! The ten benchmark functions of section IV.A (Table 1), as [`Objective`]s.
//!
//! All have their minimum 0 at the origin. Ranges: Ackley [−32, 32], the others [−100, 100].

use crate::optim::Objective;

/// A benchmark function, in the paper's order f1…f10.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Function {
    /// f1, Σ x².
    Sphere,
    /// f2, Σ 100(x_{i+1} − x_i²)² + (x_i − 1)²; minimum at (1, …, 1).
    Rosenbrock,
    /// f3, Σ x² − 10 cos(2πx) + 10.
    Rastrigin,
    /// f4, Σ x²/4000 − Π cos(x_i/√i) + 1.
    Griewank,
    /// f5, −20 exp(−0.2 √(Σx²/D)) − exp(Σ cos(2πx)/D) + 20 + e.
    Ackley,
    /// f6, the rotated hyper-ellipsoid Σ_i Σ_{j≤i} x_j².
    RotatedHyperEllipsoid,
    /// f7, Σ x² + (Σ 0.5 i x_i)² + (Σ 0.5 i x_i)⁴.
    Zakharov,
    /// f8, Schwefel's problem 2.22: Σ|x| + Π|x|.
    Schwefel222,
    /// f9, Schwefel's problem 2.21: max |x_i|.
    Schwefel221,
    /// f10, Schwefel's problem 1.2: Σ_i (Σ_{j≤i} x_j)².
    Schwefel12,
}

impl Function {
    /// f1…f10 in the paper's order.
    pub const ALL: [Function; 10] = [
        Function::Sphere,
        Function::Rosenbrock,
        Function::Rastrigin,
        Function::Griewank,
        Function::Ackley,
        Function::RotatedHyperEllipsoid,
        Function::Zakharov,
        Function::Schwefel222,
        Function::Schwefel221,
        Function::Schwefel12,
    ];

    /// `f1`…`f10`.
    pub fn code(self) -> String {
        let i = Function::ALL.iter().position(|f| *f == self).unwrap_or(0);
        format!("f{}", i + 1)
    }

    /// The function's usual name.
    pub fn name(self) -> &'static str {
        match self {
            Function::Sphere => "Sphere",
            Function::Rosenbrock => "Rosenbrock",
            Function::Rastrigin => "Rastrigin",
            Function::Griewank => "Griewank",
            Function::Ackley => "Ackley",
            Function::RotatedHyperEllipsoid => "Rotated hyper-ellipsoid",
            Function::Zakharov => "Zakharov",
            Function::Schwefel222 => "Schwefel 2.22",
            Function::Schwefel221 => "Schwefel 2.21",
            Function::Schwefel12 => "Schwefel 1.2",
        }
    }

    /// The variable range of section IV.A.
    pub fn bounds(self) -> (f64, f64) {
        match self {
            Function::Ackley => (-32.0, 32.0),
            _ => (-100.0, 100.0),
        }
    }

    /// The function in `dim` variables.
    pub fn objective(self, dim: usize) -> Benchmark {
        Benchmark {
            function: self,
            dim,
        }
    }

    /// The function's value at `x`.
    ///
    /// # Example
    /// ```
    /// use planner::functions::Function;
    /// assert_eq!(Function::Sphere.value(&[3.0, 4.0]), 25.0);
    /// assert_eq!(Function::Schwefel221.value(&[3.0, -4.0]), 4.0);
    /// assert!(Function::Ackley.value(&[0.0; 10]).abs() < 1e-15);
    /// ```
    pub fn value(self, x: &[f64]) -> f64 {
        let d = x.len() as f64;
        match self {
            Function::Sphere => x.iter().map(|v| v * v).sum(),
            Function::Rosenbrock => x
                .windows(2)
                .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (w[0] - 1.0).powi(2))
                .sum(),
            Function::Rastrigin => x
                .iter()
                .map(|v| v * v - 10.0 * (2.0 * std::f64::consts::PI * v).cos() + 10.0)
                .sum(),
            Function::Griewank => {
                let s: f64 = x.iter().map(|v| v * v).sum::<f64>() / 4000.0;
                let p: f64 = x
                    .iter()
                    .enumerate()
                    .map(|(i, v)| (v / ((i + 1) as f64).sqrt()).cos())
                    .product();
                s - p + 1.0
            }
            Function::Ackley => {
                let s: f64 = x.iter().map(|v| v * v).sum::<f64>() / d;
                let c: f64 = x
                    .iter()
                    .map(|v| (2.0 * std::f64::consts::PI * v).cos())
                    .sum::<f64>()
                    / d;
                -20.0 * (-0.2 * s.sqrt()).exp() - c.exp() + 20.0 + std::f64::consts::E
            }
            Function::RotatedHyperEllipsoid => {
                let n = x.len();
                x.iter()
                    .enumerate()
                    .map(|(i, v)| (n - i) as f64 * v * v)
                    .sum()
            }
            Function::Zakharov => {
                let s1: f64 = x.iter().map(|v| v * v).sum();
                let s2: f64 = x
                    .iter()
                    .enumerate()
                    .map(|(i, v)| 0.5 * (i + 1) as f64 * v)
                    .sum();
                s1 + s2.powi(2) + s2.powi(4)
            }
            Function::Schwefel222 => {
                x.iter().map(|v| v.abs()).sum::<f64>() + x.iter().map(|v| v.abs()).product::<f64>()
            }
            Function::Schwefel221 => x.iter().fold(0.0, |m, v| m.max(v.abs())),
            Function::Schwefel12 => {
                let mut prefix = 0.0;
                x.iter()
                    .map(|v| {
                        prefix += v;
                        prefix * prefix
                    })
                    .sum()
            }
        }
    }
}

/// A benchmark function in a fixed dimension.
#[derive(Clone, Copy, Debug)]
pub struct Benchmark {
    /// Which function.
    pub function: Function,
    /// D.
    pub dim: usize,
}

impl Objective for Benchmark {
    fn dim(&self) -> usize {
        self.dim
    }

    fn bounds(&self) -> (f64, f64) {
        self.function.bounds()
    }

    fn evaluate(&self, x: &[f64]) -> f64 {
        self.function.value(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minima_are_zero() {
        for f in Function::ALL {
            let at = if f == Function::Rosenbrock {
                vec![1.0; 10]
            } else {
                vec![0.0; 10]
            };
            assert!(f.value(&at).abs() < 1e-14, "{}", f.name());
            assert!(f.value(&[0.5; 10]) > 0.0, "{}", f.name());
        }
    }

    #[test]
    fn known_values() {
        let x = [1.0, 2.0, 3.0];
        assert_eq!(Function::RotatedHyperEllipsoid.value(&x), 1.0 + 5.0 + 14.0);
        assert_eq!(Function::Schwefel12.value(&x), 1.0 + 9.0 + 36.0);
        assert_eq!(Function::Schwefel222.value(&x), 6.0 + 6.0);
        assert_eq!(Function::Rastrigin.value(&[1.0]), 1.0);
        let s2: f64 = 0.5 + 2.0 + 4.5;
        assert_eq!(Function::Zakharov.value(&x), 14.0 + s2.powi(2) + s2.powi(4));
        assert_eq!(Function::Rosenbrock.value(&[0.0, 0.0]), 1.0);
    }
}
