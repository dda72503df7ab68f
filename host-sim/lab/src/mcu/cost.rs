//! The cost model that turns QEMU's exact instruction counts into an estimated time on a
//! real part, and the dense-layer work (multiply-accumulates) of each board configuration.
//!
//! Cost model (stated, not measured: QEMU counts instructions, not cycles), per MCU class:
//! `cycles = instructions * CPI + weight_reads * flash_penalty`, time = cycles / clock.
//! Each class's figures and their sources are in [`model`].

use firmware::attack::critic::CriticNet;
use firmware::attack::learned::HeadNet;
use firmware::attack::star::MaskNet;
use firmware::attack::AttackSpec;
use firmware::policy::VictimNet;
use serde::Serialize;

use super::Mcu;

/// Target clock of the Cortex-M4F part (MHz): an STM32F4.
pub const CLOCK_MHZ: f64 = 168.0;
/// Control period (us): 100 Hz.
pub const BUDGET_US: f64 = 10_000.0;
/// The fast control period `wcet` also checks (us): 400 Hz, the servo rate.
pub const FAST_PERIOD_US: f64 = 2_500.0;
/// Assumed cycles per instruction of the Cortex-M4F.
pub const CPI: f64 = 1.65;
/// Assumed extra cycles per weight read from the Cortex-M4F part's flash.
pub const FLASH_PENALTY_PER_WEIGHT: f64 = 1.25;

/// A cost model, as written into the JSON.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CostModel {
    /// The representative part.
    pub part: &'static str,
    /// Its clock (MHz).
    pub clock_mhz: f64,
    /// Cycles per instruction.
    pub cpi: f64,
    /// Extra cycles per weight read (flash wait states).
    pub flash_penalty_per_weight: f64,
    /// Zero-wait-state data RAM (bytes) an image's weights can be copied into at boot; an
    /// image whose static RAM and stack fit it reads its weights with no flash penalty
    /// ([`CostModel::weights_in_sram`]).
    pub sram_bytes: u64,
    /// SysTick granularity (instructions).
    pub granularity_instructions: f64,
    /// Where the figures come from, in words.
    pub note: &'static str,
}

impl CostModel {
    /// Estimated cycles of a tick of `instructions` reading `macs` weights.
    pub fn cycles(&self, instructions: u64, macs: u64) -> f64 {
        instructions as f64 * self.cpi + macs as f64 * self.flash_penalty_per_weight
    }

    /// Estimated time of a tick (us).
    pub fn micros(&self, instructions: u64, macs: u64) -> f64 {
        self.cycles(instructions, macs) / self.clock_mhz
    }

    /// The same part for an image that copies its weights into SRAM, if `ram_bytes` (its
    /// static RAM and stack) fit the part's [`CostModel::sram_bytes`]: no flash penalty.
    /// `None` when they do not fit.
    pub fn weights_in_sram(&self, ram_bytes: u64) -> Option<CostModel> {
        (ram_bytes <= self.sram_bytes).then(|| CostModel { flash_penalty_per_weight: 0.0, ..self.clone() })
    }
}

/// The cost model of `mcu`'s representative part. Every figure is an assumption with a
/// stated source, not a measurement:
/// - **Cortex-M4F, STM32F429 at 168 MHz**: CPI 1.65, the Cortex-M4 TRM's cycle table (Table
///   3-1, and Table 7-1 for the FPU: VLDM 1+N, VMUL and VADD 1, VMLA 3, VLDR 2 or 1 when
///   pipelined, a taken branch 1+P with P = 2) weighted by the instruction mix the STAR tick
///   executes, counted per instruction in a single-stepped QEMU trace
///   (`scripts/m4-cycles.sh star`: 1.634; the same trace of the previous kernel, a VLDR per
///   weight and VMLA, gave 1.93).
///   +1.25 cycles per weight (5 wait states at 168 MHz per 16-byte flash line of four
///   weights, the ART accelerator missing on streamed weights). SRAM: the STM32F429's
///   192 KiB of contiguous SRAM1-3 (zero wait states at 168 MHz; the 64 KiB CCM aside).
/// - **Cortex-M7, STM32F767 at 216 MHz**: CPI 1.1. The M7 is in-order dual-issue (LLVM's
///   Cortex-M7 model, `ARMScheduleM7.td`: issue width 2, VLDR.32 1 cycle; measured pairing
///   tables at quinapalus.com/cm7cycles.html): a weight load pairs with the previous MAC,
///   about one cycle per instruction, plus stalls on the chained accumulators. +1.0 cycle
///   per weight: the L1 D-cache (16 KiB) fills 32-byte lines of eight weights from flash at
///   7 wait states plus a bus cycle. SRAM: the 128 KiB DTCM (the AXI SRAM behind it goes
///   through the same D-cache, so it is not counted as zero-wait).
/// - **Cortex-M33, STM32U585 at 160 MHz**: CPI 1.65, the M4's figure. Arm publishes no cycle
///   table for the M33; LLVM schedules it with the M4-like model and splits VMLA into
///   VMUL + VADD for it (`ARMProcessors.td`), which the instruction counts include. +1.0
///   cycle per weight: 4 wait states per 16-byte flash line of four weights (data reads do
///   not go through the U5's instruction cache). SRAM: SRAM1-3, 768 KiB contiguous.
/// - **Cortex-M55, Alif Ensemble E7 high-performance core at 400 MHz**: CPI 2.0 (LLVM's
///   Cortex-M55 model, `ARMScheduleM55.td`: VLDR and VFMA.F32 2 cycles each, scalar FP
///   single-issue, MVE instructions two beats). No flash penalty: the weights (139 KiB) are
///   assumed copied at boot into the core's 1 MiB zero-wait-state DTCM (its SRAM here).
pub fn model(mcu: Mcu) -> CostModel {
    let granularity_instructions = 1000.0 / mcu.systick_mhz();
    let (part, clock_mhz, cpi, flash_penalty_per_weight, sram_kib, note) = match mcu {
        Mcu::M4f => (
            "STM32F429 (168 MHz)",
            CLOCK_MHZ,
            CPI,
            FLASH_PENALTY_PER_WEIGHT,
            192,
            "CPI: the Cortex-M4 TRM's cycle table over the STAR tick's traced instruction mix (scripts/m4-cycles.sh); flash: 5 wait states per 4-weight line",
        ),
        Mcu::M7 => (
            "STM32F767 (216 MHz)",
            216.0,
            1.1,
            1.0,
            128,
            "dual-issue (LLVM ARMScheduleM7.td, quinapalus cm7cycles); flash: D-cache line fills of 8 weights at 7 wait states",
        ),
        Mcu::M33 => (
            "STM32U585 (160 MHz)",
            160.0,
            CPI,
            1.0,
            768,
            "no published cycle table: the M4's CPI (LLVM schedules the M33 like the M4); flash: 4 wait states per 4-weight line",
        ),
        Mcu::M55 => (
            "Alif Ensemble E7 HP core (400 MHz)",
            400.0,
            2.0,
            0.0,
            1024,
            "LLVM ARMScheduleM55.td (VLDR, VFMA.F32 2 cycles; single-issue FP); weights copied into zero-wait DTCM",
        ),
    };
    let sram_bytes = sram_kib * 1024;
    CostModel { part, clock_mhz, cpi, flash_penalty_per_weight, sram_bytes, granularity_instructions, note }
}

/// Dense-layer multiply-accumulates of one control tick under `config` (forward and
/// backward passes count the same: the input gradient touches every weight once);
/// `imported` is an imported policy's forward MACs (its `imported` rows).
pub fn macs_of(config: &str, imported: u64) -> u64 {
    let f = VictimNet::MACS as u64;
    match config {
        "servo" => return 0,
        "imported" => return imported,
        "imported+grad" => return 2 * imported,
        _ => {}
    }
    // The victim's network alone (fixed or run-time shapes), forward, or forward + gradient.
    if let Some(net) = config.strip_prefix("net-") {
        return if net.ends_with("+grad") { 2 * f } else { f };
    }
    // A raw-unit row (`fgsm@raw`) does the same arithmetic as its normalised twin.
    let config = config.strip_suffix("@raw").unwrap_or(config);
    // The learned attacks: their networks' passes, then the policy's forward.
    let steps = |name: &str| config.strip_prefix(name).and_then(|n| n.parse::<u64>().ok());
    if let Some(k) = steps("critic-") {
        return k * 2 * CriticNet::MACS as u64 + f;
    }
    if config == "optimal" {
        return HeadNet::<34>::MACS as u64 + f;
    }
    if let Some(k) = steps("pa-ad-") {
        return HeadNet::<12>::MACS as u64 + k * 2 * f + f;
    }
    let spec = AttackSpec::TABLE.iter().find(|s| {
        let name = match s.steps() {
            Some(n) => format!("{}-{n}", s.name()),
            None if **s == AttackSpec::None => "victim".to_string(),
            None => s.name().to_string(),
        };
        name == config
    });
    match spec {
        None | Some(AttackSpec::None) | Some(AttackSpec::Random) => f,
        // clean forward + evaluations x (forward + backward) + the policy's forward
        Some(s) => {
            let mask = if *s == AttackSpec::Star { MaskNet::MACS as u64 } else { 0 };
            f + u64::from(s.evaluations()) * 2 * f + f + mask
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_class_has_a_cost_model_and_the_m4f_keeps_the_stated_figures() {
        let m4 = model(Mcu::M4f);
        assert_eq!((m4.clock_mhz, m4.cpi, m4.flash_penalty_per_weight), (168.0, 1.65, 1.25));
        assert_eq!(m4.granularity_instructions, 40.0);
        assert_eq!(model(Mcu::M55).granularity_instructions, 31.25);
        for mcu in Mcu::ALL {
            let c = model(mcu);
            assert!(c.clock_mhz > 0.0 && c.cpi > 0.0 && c.flash_penalty_per_weight >= 0.0, "{mcu}");
            // 1000 instructions reading 100 weights.
            let expected = (1000.0 * c.cpi + 100.0 * c.flash_penalty_per_weight) / c.clock_mhz;
            assert_eq!(c.micros(1000, 100), expected);
        }
    }

    #[test]
    fn weights_in_sram_drop_the_flash_penalty_only_when_they_fit() {
        let m4 = model(Mcu::M4f);
        assert_eq!(m4.sram_bytes, 192 * 1024);
        let sram = m4.weights_in_sram(150 * 1024).expect("150 KiB fits 192 KiB");
        assert_eq!(sram.micros(1000, 100), 1000.0 * 1.65 / 168.0);
        assert_eq!(m4.weights_in_sram(193 * 1024), None);
        // The M7's zero-wait DTCM is smaller than the victim and mask together (139 KiB).
        assert_eq!(model(Mcu::M7).weights_in_sram(139 * 1024), None);
    }

    #[test]
    fn mac_counts_follow_the_evaluations() {
        let f = VictimNet::MACS as u64;
        assert_eq!(f, 34 * 128 + 128 * 128 + 128 * 12);
        assert_eq!(macs_of("victim", 0), f);
        assert_eq!(macs_of("fgsm", 0), 4 * f);
        assert_eq!(macs_of("pgd-10", 0), 22 * f);
        assert_eq!(macs_of("eot-pgd-20", 0), 82 * f);
        assert_eq!(macs_of("star", 0), 4 * f + MaskNet::MACS as u64);
        assert_eq!(macs_of("servo", 0), 0);
        // Regression: raw-unit rows counted one forward pass only (14 instructions per MAC).
        assert_eq!(macs_of("pgd-10@raw", 0), macs_of("pgd-10", 0));
        assert_eq!(macs_of("net-shaped", 0), f);
        assert_eq!(macs_of("net-fixed+grad", 0), 2 * f);
        assert_eq!(macs_of("imported", 1000), 1000);
        assert_eq!(macs_of("imported+grad", 1000), 2000);
    }
}
