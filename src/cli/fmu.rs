//! `vbi fmu build` (writes the .fmu files) and `vbi fmu xml` (writes their modelDescription.xml).

use std::path::PathBuf;

use clap::{Args, Subcommand};

use crate::error::Result;

#[derive(Args, Debug)]
pub struct FmuArgs {
    #[command(subcommand)]
    pub command: FmuCommand,
}

#[derive(Subcommand, Debug)]
pub enum FmuCommand {
    /// Write Bridge.fmu, Vehicle.fmu and MovingForce.fmu (FMI 2.0 Co-Simulation, linux64), and
    /// Bridge<K>.fmu with `--contacts K` > 1.
    Build {
        /// Output folder (created if needed).
        #[arg(long, value_name = "DIR", default_value = "target/fmu")]
        out: PathBuf,
        /// Also write a Bridge with K contacts (1..=64), Bridge<K>.fmu: inputs contact[k].F,
        /// contact[k].x, contact[k].vx, outputs contact[k].w, contact[k].v (k = 1..K).
        #[arg(long, value_name = "K", default_value_t = 1)]
        contacts: usize,
    },
    /// Write the modelDescription.xml of each FMU as <Model>.xml into a folder (the checked-in
    /// set: Bridge, Vehicle, MovingForce and the 4-contact Bridge4); `--out modelDescription`
    /// regenerates the checked-in files.
    Xml {
        /// Output folder (created if needed); required, so that the checked-in files are only
        /// overwritten on purpose.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
}

pub fn run(a: FmuArgs) -> Result<()> {
    match a.command {
        FmuCommand::Build { out, contacts } => {
            let kinds = crate::fmu_build::fmu_set(contacts)?;
            let so = crate::fmu_build::find_cdylib()?;
            let paths = crate::fmu_build::build_fmus_of(&kinds, &out)?;
            println!(
                "vbi fmu build: FMI 2.0 Co-Simulation FMUs from {}",
                so.display()
            );
            for p in paths {
                let size = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
                println!("  wrote {} ({size} bytes)", p.display());
            }
        }
        FmuCommand::Xml { out } => {
            let kinds = crate::fmu_build::checked_in_models();
            for p in crate::fmu_build::write_xml(&kinds, &out)? {
                println!("wrote {}", p.display());
            }
        }
    }
    Ok(())
}
