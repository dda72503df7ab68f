//! `host-sim import` and `export-policy`.

use std::path::PathBuf;

twin! {
    /// `host-sim import` options.
    #[derive(Clone, Debug, PartialEq, clap::Args)]
    pub struct ImportArgs => crate::import::ImportOptions {
        /// The import spec (TOML; see `host-sim/lab/src/import/spec.rs` and README "Bring your own
        /// policy"); with --onnx, optional, overriding the defaults.
        #[arg(required_unless_present = "onnx")]
        pub spec: Option<PathBuf>,
        /// Where to write the weights image; its manifest goes beside it (`NAME.manifest.json`).
        #[arg(long)]
        pub out: PathBuf,
        /// An ONNX actor instead of `.safetensors` (`--onnx FILE --robot R --layout legged-gym`).
        #[command(flatten)]
        pub onnx: OnnxArgs,
    }
}

twin! {
    /// `host-sim import`'s ONNX flags.
    #[derive(Clone, Debug, Default, PartialEq, clap::Args)]
    pub struct OnnxArgs => crate::import::onnx::OnnxOptions {
        /// An ONNX actor (Isaac Lab's `policy.onnx`) instead of a spec's `.safetensors`; the spec,
        /// if given, then overrides the defaults (see `host-sim/lab/src/import/onnx/mod.rs`).
        #[arg(long, value_name = "FILE")]
        pub onnx: Option<PathBuf>,
        /// With --onnx: the robot (a folder of `robots/`).
        #[arg(long, requires = "onnx")]
        pub robot: Option<String>,
        /// With --onnx: the observation layout preset, `legged-gym` or `victim`.
        #[arg(long, requires = "onnx")]
        pub layout: Option<String>,
        /// With --onnx: the policy's joint order, as the robot's joint names, comma-separated
        /// (Isaac Lab's ANYmal: LF_HAA,LH_HAA,RF_HAA,RH_HAA,LF_HFE,...); default the robot's order.
        #[arg(long, requires = "onnx", value_delimiter = ',', value_name = "NAMES")]
        pub joint_order: Option<Vec<String>>,
    }
}

twin! {
    /// `host-sim export-policy` options.
    #[derive(Clone, Debug, PartialEq, clap::Args)]
    pub struct ExportArgs => crate::import::export::ExportOptions {
        /// A victim or shaped policy weights image.
        pub image: PathBuf,
        /// The folder to write `policy.safetensors` and `policy.import.toml` into.
        #[arg(long)]
        pub out: PathBuf,
    }
}
