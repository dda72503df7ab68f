//! `host-sim wcet --mcu` and `pil --mcu`.

/// `wcet --mcu` and `pil --mcu`: the MCU class ([`crate::mcu::Mcu`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum McuArg {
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

impl From<McuArg> for crate::mcu::Mcu {
    fn from(a: McuArg) -> Self {
        match a {
            McuArg::M4f => Self::M4f,
            McuArg::M7 => Self::M7,
            McuArg::M33 => Self::M33,
            McuArg::M55 => Self::M55,
        }
    }
}
