//! `fdic`: see `fdic --help`.

use std::io::Write;

/// Standard output that remembers its first write error (a full disk, a
/// closed pipe): the report was not delivered, and the exit code says so.
struct Checked<W: Write> {
    inner: W,
    error: Option<std::io::Error>,
}

impl<W: Write> Write for Checked<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let r = self.inner.write(buf);
        if let Err(e) = &r {
            self.error
                .get_or_insert_with(|| std::io::Error::new(e.kind(), e.to_string()));
        }
        r
    }
    fn flush(&mut self) -> std::io::Result<()> {
        let r = self.inner.flush();
        if let Err(e) = &r {
            self.error
                .get_or_insert_with(|| std::io::Error::new(e.kind(), e.to_string()));
        }
        r
    }
}

/// The stack of the thread that runs the tool: parsing and lowering are
/// recursive, to the documented depths (`MAX_NESTING`, `MAX_EXPR_DEPTH`,
/// `MAX_DEFINITION_DEPTH`), which the default 8 MiB does not always hold.
const STACK_BYTES: usize = 256 << 20;

fn main() {
    let worker = std::thread::Builder::new()
        .stack_size(STACK_BYTES)
        .spawn(run_tool)
        .expect("the main thread starts");
    let code = worker.join().unwrap_or(101);
    std::process::exit(code);
}

fn run_tool() -> i32 {
    let args: Vec<String> = std::env::args().collect();
    let stderr = std::io::stderr();
    let mut out = Checked {
        inner: std::io::BufWriter::new(std::io::stdout().lock()),
        error: None,
    };
    let mut code = fdic::run(&args, &mut out, &mut stderr.lock());
    let _ = out.flush();
    if let Some(e) = out.error {
        let _ = writeln!(stderr.lock(), "error: cannot write the output: {e}");
        code = fdic::IO_ERROR;
    }
    code
}
