//! The car models the page has loaded (`/cars/NAME.glb`, read by [`sim_core::model::read`]),
//! by name: the page loads them before a game starts, and [`crate::mesh::car_model`] draws
//! a car from its own where it is here.

use sim_core::model::CarModel;
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::rc::Rc;

thread_local! {
    static MODELS: RefCell<BTreeMap<String, Rc<CarModel>>> = const { RefCell::new(BTreeMap::new()) };
}

/// Reads `bytes` as car model `name` and keeps it (replacing one of that name); the reason
/// when it is not a car model.
pub fn load(name: &str, bytes: &[u8]) -> Result<(), String> {
    let model = sim_core::model::read(&format!("{name}.glb"), bytes)?;
    MODELS.with(|m| m.borrow_mut().insert(name.to_string(), Rc::new(model)));
    Ok(())
}

/// Car model `name`, if loaded.
pub fn get(name: &str) -> Option<Rc<CarModel>> {
    MODELS.with(|m| m.borrow().get(name).cloned())
}
