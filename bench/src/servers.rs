//! The two servers as child processes: `urbanflow-api` and Datasette on free ports of
//! loopback, waited for until they answer, killed and reaped when dropped; and what the
//! bench asks Datasette about itself (its version, the database's route).

use crate::Cli;
use crate::client::{Conn, get_json, request};
use anyhow::{Context, Result, anyhow, bail};
use std::io::{BufRead, BufReader as StdBufReader};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::RecvTimeoutError;
use std::time::{Duration, Instant};

/// How long a server may take to start answering.
const START_TIMEOUT: Duration = Duration::from_secs(120);

/// A server child process, killed and reaped when dropped (on errors as on success).
pub struct ServerProcess {
    name: &'static str,
    pub addr: SocketAddr,
    child: Child,
    /// Where its output goes, when not to us.
    log: Option<PathBuf>,
}

impl Drop for ServerProcess {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl ServerProcess {
    /// Polls `GET /-/versions.json` until it answers 200.
    pub async fn wait_ready(&mut self) -> Result<()> {
        let started = Instant::now();
        loop {
            if let Some(status) = self.child.try_wait()? {
                bail!(
                    "{} exited ({status}) before answering{}",
                    self.name,
                    self.log_tail()
                );
            }
            if let Ok(mut c) = Conn::connect(self.addr).await {
                let mut body = Vec::new();
                if let Ok(r) = c
                    .get(&request(self.addr, "/-/versions.json"), &mut body)
                    .await
                    && r.status == 200
                {
                    return Ok(());
                }
            }
            if started.elapsed() > START_TIMEOUT {
                bail!(
                    "{} did not answer within {} s{}",
                    self.name,
                    START_TIMEOUT.as_secs(),
                    self.log_tail()
                );
            }
            tokio::time::sleep(Duration::from_millis(200)).await;
        }
    }

    fn log_tail(&self) -> String {
        let Some(path) = &self.log else {
            return String::new();
        };
        let text = std::fs::read_to_string(path).unwrap_or_default();
        let lines: Vec<&str> = text.lines().collect();
        let tail = lines[lines.len().saturating_sub(15)..].join("\n  ");
        format!("; its output ({}):\n  {tail}", path.display())
    }
}

/// Starts `urbanflow-api` on a free port and reads its address off its first line.
pub fn start_ours(cli: &Cli) -> Result<ServerProcess> {
    let mut child = Command::new(&cli.server)
        .arg("--db")
        .arg(&cli.db)
        .arg("--data-dir")
        .arg(&cli.data_dir)
        .args(["--listen", "127.0.0.1:0"])
        .args(["--cache-mib", &cli.cache_mib.to_string()])
        .env("NO_COLOR", "1")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .with_context(|| format!("starting {}", cli.server.display()))?;
    let stdout = child.stdout.take().context("the server's stdout")?;
    let stderr = child.stderr.take().context("the server's stderr")?;
    let mut guard = ServerProcess {
        name: "urbanflow-api",
        addr: SocketAddr::from(([127, 0, 0, 1], 0)),
        child,
        log: None,
    };
    // A thread reads the server's stdout: it hands over the address line, then drains
    // the rest so that the server never blocks on a full pipe.
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut tx = Some(tx);
        for line in StdBufReader::new(stdout).lines() {
            let Ok(line) = line else { break };
            if let Some(addr) = line
                .strip_prefix("UrbanFlow API on http://")
                .and_then(|rest| rest.split('/').next())
                && let Some(tx) = tx.take()
            {
                let _ = tx.send(addr.to_string());
            } else if tx.is_some() {
                eprintln!("[urbanflow-api] {line}");
            }
        }
    });
    // Another passes its logs (on stderr) on to ours, each line marked as the server's.
    let logs = std::thread::spawn(move || {
        for line in StdBufReader::new(stderr).lines() {
            let Ok(line) = line else { break };
            eprintln!("[urbanflow-api] {line}");
        }
    });
    let addr = rx.recv_timeout(START_TIMEOUT).map_err(|e| {
        if e == RecvTimeoutError::Disconnected {
            // Its stdout closed: it is exiting, and what it said goes out before our error.
            let _ = logs.join();
        }
        let status = guard.child.try_wait().ok().flatten();
        match status {
            Some(s) => anyhow!(
                "{} exited ({s}) without printing its address",
                cli.server.display()
            ),
            None => anyhow!("{} printed no address", cli.server.display()),
        }
    })?;
    guard.addr = addr
        .parse()
        .with_context(|| format!("the server's address {addr:?}"))?;
    Ok(guard)
}

/// Starts Datasette on a free port, its output into a log under `tmp`.
pub fn start_datasette(cli: &Cli, tmp: &Path) -> Result<ServerProcess> {
    let port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    let log = tmp.join("datasette.log");
    let out = std::fs::File::create(&log)?;
    let child = Command::new(&cli.datasette)
        .arg("serve")
        .arg("-i")
        .arg(&cli.db)
        .args(["--host", "127.0.0.1", "--port", &port.to_string()])
        .args(["--setting", "max_returned_rows", "100000"])
        .args(["--setting", "sql_time_limit_ms", "20000"])
        // Datasette at its fastest: no facet suggestions (the URLs also skip the row
        // count and suggestions, which cost it 20-40x on these tables).
        .args(["--setting", "suggest_facets", "off"])
        .stdin(Stdio::null())
        .stdout(out.try_clone()?)
        .stderr(out)
        .spawn()
        .with_context(|| format!("starting {}", cli.datasette.display()))?;
    Ok(ServerProcess {
        name: "datasette",
        addr: SocketAddr::from(([127, 0, 0, 1], port)),
        child,
        log: Some(log),
    })
}

/// Fetches `path` once on a fresh connection and parses its JSON.

pub async fn datasette_version(addr: SocketAddr) -> Result<String> {
    let v = get_json(addr, "/-/versions.json").await?;
    Ok(v["datasette"]["version"]
        .as_str()
        .unwrap_or("unknown")
        .to_string())
}

/// The database's route in Datasette's URLs: the route it reports for the database
/// named `stem`, tilde-encoded as Datasette's own links are.
pub async fn datasette_route(addr: SocketAddr, stem: &str) -> Result<String> {
    let v = get_json(addr, "/-/databases.json").await?;
    let dbs = v.as_array().context("/-/databases.json is not a list")?;
    let db = dbs
        .iter()
        .find(|d| d["name"].as_str() == Some(stem))
        .with_context(|| format!("datasette serves no database named {stem:?}: {v}"))?;
    Ok(tilde_encode(db["route"].as_str().unwrap_or(stem)))
}

/// Datasette's tilde encoding: bytes other than `A-Za-z0-9_-` as `~XX`, spaces as `+`.
fn tilde_encode(s: &str) -> String {
    s.bytes()
        .map(|b| match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'_' | b'-' => char::from(b).to_string(),
            b' ' => "+".to_string(),
            _ => format!("~{b:02X}"),
        })
        .collect()
}
