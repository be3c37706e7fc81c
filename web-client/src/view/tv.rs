//! The trackside TV camera's posts: stands beside the drive line at even spacing, on
//! alternate sides, a few metres up. The TV camera looks from the post nearest the followed
//! car and zooms to keep the car a steady size, so the picture cuts from post to post as
//! the car drives past them, as a race broadcast does.

use glam::DVec3;

/// Posts are this far apart along the drive line, m. Raising it makes longer shots from
/// farther away, cut less often.
pub const TV_SPACING_M: f64 = 140.0;
/// How far beside the drive line a post stands, m (past the edge of the road and its
/// kerbs). Raising it looks from farther off the road.
pub const TV_SIDE_M: f64 = 18.0;
/// How high a post's lens is above the drive line, m. Raising it looks down on the cars more.
pub const TV_HEIGHT_M: f64 = 6.0;

/// Where the TV camera may stand, world m.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TvPosts {
    posts: Vec<DVec3>,
    /// The drive line they stand along: its knot count and first knot (a new track's line
    /// differs in one of them).
    of: (usize, DVec3),
}

impl TvPosts {
    /// Posts every [`TV_SPACING_M`] along `line` (its knots, in driving order), the first
    /// at its start, alternately to the left and to the right.
    pub fn along(line: &[DVec3]) -> TvPosts {
        let mut posts = Vec::new();
        let mut to_next = 0.0;
        for w in line.windows(2) {
            let (a, b) = (w[0], w[1]);
            let d = b - a;
            let length = d.length();
            if length <= f64::EPSILON {
                continue;
            }
            let flat = DVec3::new(d.x, d.y, 0.0).normalize_or(DVec3::Y);
            let left = DVec3::new(-flat.y, flat.x, 0.0);
            let mut s = to_next;
            while s < length {
                let side = if posts.len() % 2 == 0 { 1.0 } else { -1.0 };
                posts.push(a + d * (s / length) + left * side * TV_SIDE_M + DVec3::Z * TV_HEIGHT_M);
                s += TV_SPACING_M;
            }
            to_next = s - length;
        }
        TvPosts {
            posts,
            of: (line.len(), line.first().copied().unwrap_or_default()),
        }
    }

    /// Whether these stand along `line`.
    pub fn are_along(&self, line: &[DVec3]) -> bool {
        self.of == (line.len(), line.first().copied().unwrap_or_default())
    }

    /// The post nearest `at` (none on a track without a drive line).
    pub fn nearest(&self, at: DVec3) -> Option<DVec3> {
        self.posts
            .iter()
            .copied()
            .min_by(|a, b| a.distance_squared(at).total_cmp(&b.distance_squared(at)))
    }

    pub fn len(&self) -> usize {
        self.posts.len()
    }

    pub fn is_empty(&self) -> bool {
        self.posts.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A straight 1 km along +y, in 10 m knots.
    fn straight() -> Vec<DVec3> {
        (0..=100)
            .map(|k| DVec3::new(0.0, k as f64 * 10.0, 0.0))
            .collect()
    }

    #[test]
    fn posts_stand_evenly_along_the_line_on_alternate_sides_above_it() {
        let tv = TvPosts::along(&straight());
        // 0, 140, ... 980 m: eight posts.
        assert_eq!(tv.len(), 8);
        for (k, p) in tv.posts.iter().enumerate() {
            assert!((p.y - k as f64 * TV_SPACING_M).abs() < 1e-9, "{p}");
            let side = if k % 2 == 0 { -1.0 } else { 1.0 };
            assert!((p.x - side * TV_SIDE_M).abs() < 1e-9, "{p}");
            assert!((p.z - TV_HEIGHT_M).abs() < 1e-9, "{p}");
        }
    }

    #[test]
    fn the_camera_cuts_to_the_next_post_half_way_between_two() {
        let tv = TvPosts::along(&straight());
        let at = |y: f64| tv.nearest(DVec3::new(0.0, y, 0.0)).unwrap().y;
        assert_eq!(at(60.0), 0.0);
        assert_eq!(at(80.0), 140.0);
        assert_eq!(at(200.0), 140.0);
        assert_eq!(at(215.0), 280.0);
    }

    #[test]
    fn a_new_line_is_told_from_the_one_the_posts_stand_along() {
        let line = straight();
        let tv = TvPosts::along(&line);
        assert!(tv.are_along(&line));
        assert!(!tv.are_along(&line[1..]));
        assert!(TvPosts::along(&[]).nearest(DVec3::ZERO).is_none());
    }
}
