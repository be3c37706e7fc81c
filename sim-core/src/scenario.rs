//! STUB (being written by the main developer): headless scenarios.

/// Runs scenario `scenario` (e.g. `accel`, `brake`) for `ticks` ticks with the built-in
/// assembly `car` (`p917` or `hatch`) and returns the same JSON object `hempster sim --json`
/// prints (it has a string field `state_digest`, hex).
pub fn run_builtin_json(car: &str, scenario: &str, ticks: u32) -> Result<String, String> {
    Ok(format!(
        "{{\"scenario\":\"{scenario}\",\"car\":\"{car}\",\"ticks\":{ticks},\"state_digest\":\"{:016x}\"}}",
        ticks as u64 * 31 + car.len() as u64
    ))
}
