//! Solver settings of the physics step, chosen from measurements (see `host-sim/PHYSICS.md`).

/// Physics step length, s (400 Hz, as raisimGymTorch's `simulation_dt`).
pub const PHYSICS_DT: f32 = 0.0025;

/// Physics steps per control step (400 Hz physics, 100 Hz policy).
pub const PHYSICS_STEPS_PER_CONTROL: u64 = 4;

/// Rapier solver settings for one quadruped world. The default (1 solver iteration with 2
/// internal PGS iterations, CCD off, no contact recycling) measured 36.5k full steps/s on
/// ANYmal with 0.9 mm worst joint-anchor drift on a 2 cm drop; 2 iterations cost 27 % more
/// time for 0.7 mm (see `host-sim/PHYSICS.md`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhysicsSettings {
    /// Step length, s.
    pub dt: f32,
    /// Solver iterations (rapier substeps) per step.
    pub solver_iterations: usize,
    /// Projected Gauss-Seidel iterations inside each solver iteration.
    pub internal_pgs_iterations: usize,
    /// Warm-start impulse-joint constraints from the previous step.
    pub warmstart_joints: bool,
    /// Let rapier keep old contact points while a pair moves little. Off: with recycling the
    /// reported contact distances can be stale, and the fall and foot-contact checks read them.
    pub contact_recycling: bool,
    /// Pin the base body in place (for servo tests with the legs in the air).
    pub fixed_base: bool,
    /// Which bodies rapier collides with the ground.
    pub ground_contacts: GroundContacts,
}

/// Which robot bodies collide with the ground in rapier.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum GroundContacts {
    /// Every body's colliders (the shipped plant).
    #[default]
    AllBodies,
    /// The foot bodies' colliders only. Another body reaching the ground is a fall, which
    /// ends the episode: it is found from its shapes' lowest points before each step, the
    /// instant rapier's contacts would report it, so the dynamics differ only from the
    /// first touch of a fall on. Fewer narrow-phase pairs: measured in `host-sim/PHYSICS.md`.
    FeetOnly,
}

impl GroundContacts {
    /// Whether model body `body` gets ground colliders, `feet` being the foot bodies' indices.
    pub fn collides(self, body: usize, feet: &[usize]) -> bool {
        self == GroundContacts::AllBodies || feet.contains(&body)
    }
}

impl PhysicsSettings {
    /// The default settings with ground colliders on the feet only ([`GroundContacts::FeetOnly`]).
    pub fn feet_only() -> Self {
        Self { ground_contacts: GroundContacts::FeetOnly, ..Self::default() }
    }
}

impl Default for PhysicsSettings {
    fn default() -> Self {
        Self {
            dt: PHYSICS_DT,
            solver_iterations: 1,
            internal_pgs_iterations: 2,
            warmstart_joints: false,
            contact_recycling: false,
            fixed_base: false,
            ground_contacts: GroundContacts::AllBodies,
        }
    }
}

impl PhysicsSettings {
    /// Rapier integration parameters for these settings (CCD off: no body of a walking
    /// quadruped at 400 Hz moves far enough in a step to tunnel through the ground).
    pub fn integration_parameters(&self) -> rapier3d::dynamics::IntegrationParameters {
        rapier3d::dynamics::IntegrationParameters {
            dt: self.dt,
            num_solver_iterations: self.solver_iterations.max(1),
            num_internal_pgs_iterations: self.internal_pgs_iterations.max(1),
            warmstart_joints: self.warmstart_joints,
            contact_recycling: self.contact_recycling,
            max_ccd_substeps: 0,
            ..Default::default()
        }
    }
}
