//! The Cortex-M side of the host: the MCU classes modelled ([`Mcu`]), the board program's
//! build ([`board`]), the QEMU runner ([`qemu`]) and the cost model that turns instruction
//! counts into time ([`cost`]), shared by `host-sim wcet`, `pil` and `check`'s timing rows.

pub mod board;
pub mod cost;
pub mod qemu;

use self::cost::CostModel;

/// An MCU class: a Cortex-M core, the QEMU machine that emulates it, the Rust target the
/// board program is built for, and the cost model of a representative part.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Mcu {
    /// Cortex-M4F on `mps2-an386`, costed as an STM32F429 at 168 MHz (the default).
    M4f,
    /// Cortex-M7 on `mps2-an500`, costed as an STM32F767 at 216 MHz.
    M7,
    /// Cortex-M33 on `mps2-an505`, costed as an STM32U585 at 160 MHz.
    M33,
    /// Cortex-M55 on `mps3-an547` (scalar and auto-vectorised Helium code as LLVM emits it
    /// for the core), costed as an Alif Ensemble E7 high-performance core at 400 MHz.
    M55,
}

impl Mcu {
    /// Every class, the default first.
    pub const ALL: [Mcu; 4] = [Mcu::M4f, Mcu::M7, Mcu::M33, Mcu::M55];

    /// The `--mcu` name (`m4f`, `m7`, `m33`, `m55`), also the board build's `STAR_BOARD_MCU`.
    pub fn name(self) -> &'static str {
        match self {
            Mcu::M4f => "m4f",
            Mcu::M7 => "m7",
            Mcu::M33 => "m33",
            Mcu::M55 => "m55",
        }
    }

    /// The Rust target (the M55 through the v8-M mainline target with `target-cpu`: the
    /// cross rustc has no `thumbv8.1m.main-none-eabihf`).
    pub fn target(self) -> &'static str {
        match self {
            Mcu::M4f | Mcu::M7 => "thumbv7em-none-eabihf",
            Mcu::M33 | Mcu::M55 => "thumbv8m.main-none-eabihf",
        }
    }

    /// `-C target-cpu` of the build (none for the M4F: the generic `thumbv7em` code).
    pub fn target_cpu(self) -> Option<&'static str> {
        match self {
            Mcu::M4f => None,
            Mcu::M7 => Some("cortex-m7"),
            Mcu::M33 => Some("cortex-m33"),
            Mcu::M55 => Some("cortex-m55"),
        }
    }

    /// Whether the core's FPU does double precision in hardware (LLVM enables it for
    /// `target-cpu` cortex-m7 and cortex-m55): the board builds with the firmware feature
    /// `hw-f64` then.
    pub fn has_double_fpu(self) -> bool {
        matches!(self, Mcu::M7 | Mcu::M55)
    }

    /// QEMU's `-machine` and `-cpu`.
    pub fn qemu(self) -> (&'static str, &'static str) {
        match self {
            Mcu::M4f => ("mps2-an386", "cortex-m4"),
            Mcu::M7 => ("mps2-an500", "cortex-m7"),
            Mcu::M33 => ("mps2-an505", "cortex-m33"),
            Mcu::M55 => ("mps3-an547", "cortex-m55"),
        }
    }

    /// The machine's SysTick clock (MHz): under `-icount shift=0` one SysTick count is
    /// `1000 / MHz` instructions (the board program's granularity).
    pub fn systick_mhz(self) -> f64 {
        match self {
            Mcu::M4f | Mcu::M7 => 25.0,
            Mcu::M33 => 20.0,
            Mcu::M55 => 32.0,
        }
    }

    /// The core's name.
    pub fn core(self) -> &'static str {
        match self {
            Mcu::M4f => "Cortex-M4F",
            Mcu::M7 => "Cortex-M7",
            Mcu::M33 => "Cortex-M33",
            Mcu::M55 => "Cortex-M55",
        }
    }

    /// The cost model of the class's representative part ([`cost::model`]).
    pub fn cost(self) -> CostModel {
        cost::model(self)
    }
}

impl std::fmt::Display for Mcu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
