// mimalloc keeps freed memory for reuse: the sweep allocates and frees large per-point buffers
// thousands of times, and the system allocator handed them back to the kernel, which then
// zeroed fresh pages for the next point (11 % of a sweep's time in `clear_page`).
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> std::process::ExitCode {
    cbmot::cli::main()
}
