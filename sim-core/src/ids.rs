//! Stable entity ids shared by the physics, the network and the renderer (seed 3.4.1).
//!
//! Before an object is built, [`IdDatabase::create_ids`] hands out a run of consecutive ids
//! for it: a car takes five, one for its body and one per wheel. Anyone can later look an id
//! up by the part's name and the object's group (one group per player).

use std::collections::BTreeMap;

/// A stable id. Never reused within one world; `u32` so it serializes the same everywhere.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct EntityId(pub u32);

/// Hands out ids and finds them again by `(group, part name)`.
#[derive(Clone, Debug, Default)]
pub struct IdDatabase {
    next: u32,
    by_name: BTreeMap<(u32, String), EntityId>,
}

impl IdDatabase {
    /// Creates one id per name in `parts`, all in `group`, consecutive, in order.
    pub fn create_ids(&mut self, group: u32, parts: &[&str]) -> Vec<EntityId> {
        parts
            .iter()
            .map(|part| {
                let id = EntityId(self.next);
                self.next += 1;
                self.by_name.insert((group, (*part).to_owned()), id);
                id
            })
            .collect()
    }

    /// The id of part `name` of the object in `group`, if it was created.
    pub fn lookup(&self, group: u32, name: &str) -> Option<EntityId> {
        self.by_name.get(&(group, name.to_owned())).copied()
    }

    /// How many ids have been handed out.
    pub fn len(&self) -> u32 {
        self.next
    }

    /// True before the first id is handed out.
    pub fn is_empty(&self) -> bool {
        self.next == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_car_gets_five_consecutive_ids_found_again_by_name() {
        let mut db = IdDatabase::default();
        let parts = ["Body", "Wheel_FL", "Wheel_FR", "Wheel_RL", "Wheel_RR"];
        let a = db.create_ids(0, &parts);
        let b = db.create_ids(1, &parts);
        assert_eq!(a.iter().map(|id| id.0).collect::<Vec<_>>(), [0, 1, 2, 3, 4]);
        assert_eq!(b[0], EntityId(5));
        assert_eq!(db.lookup(1, "Wheel_FR"), Some(EntityId(7)));
        assert_eq!(db.lookup(2, "Body"), None);
        assert_eq!(db.len(), 10);
    }
}
