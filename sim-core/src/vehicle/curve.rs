//! Piecewise-linear curves, e.g. engine torque against engine speed.

/// A curve through points sorted by x; linear between points, constant beyond the ends.
#[derive(Clone, Debug, PartialEq)]
pub struct Curve {
    points: Vec<(f32, f32)>,
}

impl Curve {
    /// `points` must be non-empty and sorted by strictly increasing x (the blueprint loader
    /// checks this for curves from files).
    pub fn new(points: Vec<(f32, f32)>) -> Self {
        assert!(!points.is_empty(), "a curve needs at least one point");
        Curve { points }
    }

    /// The curve's value at `x`.
    pub fn eval(&self, x: f32) -> f32 {
        let p = &self.points;
        if x <= p[0].0 {
            return p[0].1;
        }
        // Few points (under ten): a linear scan beats a binary search.
        for w in p.windows(2) {
            let ((x0, y0), (x1, y1)) = (w[0], w[1]);
            if x <= x1 {
                return y0 + (y1 - y0) * (x - x0) / (x1 - x0);
            }
        }
        p[p.len() - 1].1
    }

    pub fn points(&self) -> &[(f32, f32)] {
        &self.points
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curve_interpolates_linearly_and_holds_its_ends() {
        let c = Curve::new(vec![(0.0, 100.0), (100.0, 300.0), (300.0, 200.0)]);
        assert_eq!(c.eval(-5.0), 100.0);
        assert_eq!(c.eval(0.0), 100.0);
        assert_eq!(c.eval(25.0), 150.0); // a quarter of the way from 100 to 300
        assert_eq!(c.eval(100.0), 300.0);
        assert_eq!(c.eval(200.0), 250.0); // half way down from 300 to 200
        assert_eq!(c.eval(1000.0), 200.0);
    }
}
