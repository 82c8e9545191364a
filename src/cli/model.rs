/// Arguments (not implemented yet).
#[derive(clap::Args)]
pub struct InfoArgs {}

pub fn run_info(_args: InfoArgs) -> anyhow::Result<()> {
    anyhow::bail!("this subcommand is not implemented yet")
}
