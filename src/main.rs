// mimalloc reuses freed memory well: a sweep allocates and frees large per-point buffers
// thousands of times, and the 270-point benchmark sweep took 257 s with it against 288 s with the
// system allocator (docs/sweep.md#speed; a single `eval` is slightly slower with it).
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> std::process::ExitCode {
    cbmot::cli::main()
}
