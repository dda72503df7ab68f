//! Observation dimensions for people: a robot's leg layout from its `robot.toml` leg names,
//! and the display order figures and reports use (body state, then the legs FR, FL, HR, HL
//! with each leg's hip/thigh/calf angles and velocities together).

use firmware::obs::{idx, Leg, LegLayout, OBS_DIM};

use crate::robot_config::RobotConfig;

/// The leg a `robot.toml` leg name means (ANYmal's LF/RF/LH/RH or Unitree's FL/FR/RL/RR).
pub fn leg_named(name: &str) -> Option<Leg> {
    Some(match name {
        "LF" | "FL" => Leg::FrontLeft,
        "RF" | "FR" => Leg::FrontRight,
        "LH" | "HL" | "RL" => Leg::HindLeft,
        "RH" | "HR" | "RR" => Leg::HindRight,
        _ => return None,
    })
}

/// The robot's leg layout, or the name of a leg that is not understood.
pub fn leg_layout(robot: &RobotConfig) -> Result<LegLayout, String> {
    let mut legs = [Leg::FrontLeft; 4];
    for (slot, name) in legs.iter_mut().zip(&robot.legs) {
        *slot = leg_named(name)
            .ok_or_else(|| format!("{}: unknown leg name `{name}`", robot.source.display()))?;
    }
    Ok(LegLayout { legs })
}

/// A group of observation dimensions shown together.
#[derive(Clone, Debug, PartialEq)]
pub struct DimGroup {
    /// Its caption ("body", "FR", ...).
    pub name: String,
    /// Its observation indices, in display order.
    pub dims: Vec<usize>,
}

/// Body state, then FR, FL, HR, HL (the paper's figure order): every index once.
pub fn display_groups(layout: &LegLayout) -> Vec<DimGroup> {
    let mut groups = vec![DimGroup { name: "body".into(), dims: idx::BODY.to_vec() }];
    for leg in [Leg::FrontRight, Leg::FrontLeft, Leg::HindRight, Leg::HindLeft] {
        if let Some(dims) = layout.leg_dims(leg) {
            groups.push(DimGroup { name: leg.short().into(), dims: dims.to_vec() });
        }
    }
    groups
}

/// The label of dimension `i` ("FR thigh vel", "ang vel z", ...).
pub fn label(layout: &LegLayout, i: usize) -> String {
    layout.describe(i).map(|d| d.to_string()).unwrap_or_else(|| format!("dim {i}"))
}

/// All labels in index order.
pub fn labels(layout: &LegLayout) -> Vec<String> {
    (0..OBS_DIM).map(|i| label(layout, i)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_order_covers_every_dimension_once() {
        for layout in [LegLayout::ANYMAL, LegLayout::ALIENGO] {
            let mut seen: Vec<usize> = display_groups(&layout).iter().flat_map(|g| g.dims.clone()).collect();
            assert_eq!(seen.len(), OBS_DIM);
            seen.sort();
            assert_eq!(seen, (0..OBS_DIM).collect::<Vec<_>>());
        }
    }

    #[test]
    fn shipped_robots_have_known_legs() {
        let anymal = crate::robots::load_named("anymal").unwrap();
        assert_eq!(leg_layout(&anymal).unwrap(), LegLayout::ANYMAL);
        let aliengo = crate::robots::load_named("aliengo").unwrap();
        assert_eq!(leg_layout(&aliengo).unwrap(), LegLayout::ALIENGO);
        assert_eq!(label(&LegLayout::ALIENGO, 4), "FR hip angle");
        assert_eq!(leg_named("XX"), None);
    }
}
