//! The companion's spatial memory of lidar points (pure): one point per `voxel_m` cell with the
//! time it was last seen. A forward lidar stops seeing what is beside and behind the vehicle as
//! soon as it turns; through real PX4 a vehicle hovering beside a trunk it had seen, its heading
//! away, forgot the trunk once the planner's point buffer ran out and flew into it
//! (docs/results/obstacle_memory). What was seen near the vehicle is therefore kept for as long as
//! the vehicle stays near, up to `max_age_s`.
use fafp_types::Vec3;
use std::collections::HashMap;

type Cell = (i32, i32, i32);

#[derive(Clone, Debug)]
pub struct ObstacleMemory {
    voxel_m: f32,
    max_age_s: f64,
    /// Cell → (the newest point seen in it, when).
    cells: HashMap<Cell, (Vec3, f64)>,
}

impl ObstacleMemory {
    pub fn new(voxel_m: f32, max_age_s: f64) -> Self {
        ObstacleMemory { voxel_m, max_age_s, cells: HashMap::new() }
    }

    fn cell(&self, p: &Vec3) -> Cell {
        let q = |v: f32| (v / self.voxel_m).floor() as i32;
        (q(p.x), q(p.y), q(p.z))
    }

    /// Remember the points of a cloud measured at `stamp`, and forget cells not seen for
    /// `max_age_s`.
    pub fn insert(&mut self, stamp: f64, points: &[Vec3]) {
        for p in points {
            let c = self.cell(p);
            self.cells.insert(c, (*p, stamp));
        }
        let max_age = self.max_age_s;
        self.cells.retain(|_, (_, seen)| stamp - *seen <= max_age);
    }

    /// Points last seen more than `fresh_s` and at most `max_age_s` before `now` that lie within
    /// `radius` of `center` (horizontally: a trunk beside the vehicle is near whatever its height).
    /// The points seen within `fresh_s` are what the caller has as raw clouds.
    pub fn older_near(&self, now: f64, fresh_s: f64, center: &Vec3, radius: f32) -> impl Iterator<Item = &Vec3> {
        self.older_near_seen(now, fresh_s, center, radius).map(|(p, _)| p)
    }

    /// [`Self::older_near`] with the time each point was last seen.
    pub fn older_near_seen(&self, now: f64, fresh_s: f64, center: &Vec3, radius: f32) -> impl Iterator<Item = (&Vec3, f64)> {
        let (c, r2, max_age) = (*center, radius * radius, self.max_age_s);
        self.cells.values().filter(move |(p, seen)| {
            let age = now - seen;
            age > fresh_s && age <= max_age && (p - c).xy().norm_squared() <= r2
        }).map(|(p, seen)| (p, *seen))
    }

    pub fn len(&self) -> usize {
        self.cells.len()
    }

    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_one_point_per_cell_and_forgets_by_age() {
        let mut m = ObstacleMemory::new(0.1, 10.0);
        m.insert(0.0, &[Vec3::new(1.01, 0.01, 2.43), Vec3::new(1.04, 0.03, 2.46), Vec3::new(5.05, 0.05, 2.45)]);
        assert_eq!(m.len(), 2, "the two points 3 cm apart share a cell");
        let near = |m: &ObstacleMemory, now: f64| m.older_near(now, 3.0, &Vec3::new(0.0, 0.0, 2.5), 2.0).count();
        assert_eq!(near(&m, 2.0), 0, "still fresh: the raw clouds have it");
        assert_eq!(near(&m, 4.0), 1, "older than fresh_s and within 2 m");
        assert_eq!(near(&m, 11.0), 0, "older than max_age_s");
        // Seen again: the cell's time moves on; an insert forgets cells past max_age_s.
        m.insert(9.0, &[Vec3::new(1.02, 0.02, 2.44)]);
        assert_eq!(near(&m, 13.0), 1);
        m.insert(12.0, &[]);
        assert_eq!(m.len(), 1, "the far point last seen at 0 s is gone");
        assert_eq!(m.older_near(13.0, 3.0, &Vec3::new(4.0, 0.0, 0.0), 2.0).count(), 0, "more than 2 m from the vehicle");
        assert_eq!(m.older_near(13.0, 3.0, &Vec3::new(1.0, 0.0, 9.0), 0.5).count(), 1, "nearness is horizontal");
    }
}
