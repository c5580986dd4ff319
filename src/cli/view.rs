//! `bonefrac view DIR [--port P] [--static OUT]`: the dataset viewer on
//! localhost (std TcpListener, one thread per connection), or written as a
//! self-contained folder.

use anyhow::{Context, Result, bail};
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args)]
pub struct ViewArgs {
    /// The dataset folder (the `--out` of `generate`; a symlink to a version folder is followed).
    dir: PathBuf,
    /// Port on 127.0.0.1; 0 picks a free one (printed).
    #[arg(long, default_value_t = 8000)]
    port: u16,
    /// Address to listen on (localhost by default; the viewer has no authentication).
    #[arg(long, default_value = "127.0.0.1")]
    host: String,
    /// Write a self-contained copy of the viewer into OUT instead of serving.
    #[arg(long = "static", value_name = "OUT")]
    static_out: Option<PathBuf>,
}

pub fn run_view(a: ViewArgs) -> Result<ExitCode> {
    if !a.dir.join("cases.parquet").is_file() {
        bail!(
            "{}: not a dataset folder (no cases.parquet; run `bonefrac generate --out {}` first)",
            a.dir.display(),
            a.dir.display()
        );
    }
    // Pin the published version (DIR links to it): every request reads the
    // same snapshot while a nightly run publishes the next one.
    let root =
        bonefrac::dataset::pin(&a.dir).with_context(|| format!("resolving {}", a.dir.display()))?;
    if let Some(out) = &a.static_out {
        let t = std::time::Instant::now();
        let n = bonefrac::view::write_static(&root, out)
            .with_context(|| format!("writing the viewer into {}", out.display()))?;
        println!(
            "wrote {n} files into {} in {:.1} s; serve it with any static file server, e.g. \
             `python3 -m http.server -d {}`",
            out.display(),
            t.elapsed().as_secs_f64(),
            out.display()
        );
        return Ok(ExitCode::SUCCESS);
    }
    let addr = format!("{}:{}", a.host, a.port);
    let listener =
        std::net::TcpListener::bind(&addr).with_context(|| format!("listening on {addr}"))?;
    let local = listener.local_addr().map(|s| s.to_string()).unwrap_or(addr);
    // The first line is what scripts wait for (CI reads the address from it).
    println!("serving {} at http://{local}/", a.dir.display());
    use std::io::Write;
    let _ = std::io::stdout().flush();
    if root != a.dir {
        eprintln!("{}: version {}", a.dir.display(), root.display());
    }
    std::thread::scope(|s| {
        for stream in listener.incoming().flatten() {
            let root = &root;
            s.spawn(move || handle(root, stream));
        }
    });
    Ok(ExitCode::SUCCESS)
}

/// One request on one connection (HTTP/1.1 with `Connection: close`): GET
/// or HEAD, answered by [`bonefrac::view::respond`].
fn handle(root: &std::path::Path, mut stream: std::net::TcpStream) {
    use std::io::{BufRead, BufReader, Write};
    let _ = stream.set_read_timeout(Some(std::time::Duration::from_secs(30)));
    let Ok(clone) = stream.try_clone() else {
        return;
    };
    let mut reader = BufReader::new(clone);
    let mut line = String::new();
    if reader.read_line(&mut line).is_err() {
        return;
    }
    // The headers: read to the blank line (the body of a GET is ignored).
    let mut h = String::new();
    while reader.read_line(&mut h).is_ok_and(|n| n > 0) && h != "\r\n" && h != "\n" {
        h.clear();
    }
    let mut parts = line.split_whitespace();
    let (method, url) = (parts.next().unwrap_or(""), parts.next().unwrap_or(""));
    let (status, content_type, body) = if method != "GET" && method != "HEAD" {
        (405, "text/plain; charset=utf-8", b"GET only".to_vec())
    } else {
        match bonefrac::view::respond(root, url) {
            Ok(r) => (200, r.content_type, r.body),
            Err(e) => {
                if e.status() >= 500 {
                    eprintln!("view: {url}: {e}");
                }
                (
                    e.status(),
                    "text/plain; charset=utf-8",
                    e.to_string().into_bytes(),
                )
            }
        }
    };
    let reason = match status {
        200 => "OK",
        400 => "Bad Request",
        403 => "Forbidden",
        404 => "Not Found",
        405 => "Method Not Allowed",
        _ => "Internal Server Error",
    };
    let head = format!(
        "HTTP/1.1 {status} {reason}\r\nContent-Type: {content_type}\r\nContent-Length: {}\r\n\
         Cache-Control: no-store\r\nX-Content-Type-Options: nosniff\r\nConnection: close\r\n\r\n",
        body.len()
    );
    let _ = stream.write_all(head.as_bytes());
    if method != "HEAD" {
        let _ = stream.write_all(&body);
    }
    let _ = stream.flush();
    let _ = stream.shutdown(std::net::Shutdown::Write);
}
