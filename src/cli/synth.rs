pub fn run(_a: SynthArgs) -> anyhow::Result<()> {
    todo!()
}
#[derive(clap::Args, Debug)]
pub struct SynthArgs {}
