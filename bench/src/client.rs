//! A minimal HTTP/1.1 client on tokio `TcpStream`s, enough for a load generator: the
//! request bytes, one keep-alive connection reading the status line, the headers and a
//! body by `Content-Length` or chunked, a send that reopens a connection the server
//! closed, and a one-off GET of JSON.

use anyhow::{Context, Result, anyhow, ensure};
use std::net::SocketAddr;
use tokio::io::{AsyncBufReadExt, AsyncReadExt, AsyncWriteExt, BufReader};
use tokio::net::TcpStream;

/// `GET path` with the headers HTTP/1.1 asks for.
pub fn request(addr: SocketAddr, path: &str) -> Vec<u8> {
    format!("GET {path} HTTP/1.1\r\nHost: {addr}\r\n\r\n").into_bytes()
}

/// `POST path` with a JSON body.
pub fn post_request(addr: SocketAddr, path: &str, body: &str) -> Vec<u8> {
    format!(
        "POST {path} HTTP/1.1\r\nHost: {addr}\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    )
    .into_bytes()
}

/// Why a request failed.
#[derive(Debug)]
pub enum Failure {
    Connect(std::io::Error),
    /// The server closed the connection before any byte of the answer.
    Closed,
    /// The connection broke while reading the answer, or it made no sense.
    Broken(String),
    /// The body ended before its length.
    ShortBody,
    Status(u16),
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Failure::Connect(e) => write!(f, "connecting: {e}"),
            Failure::Closed => write!(f, "connection closed before the answer"),
            Failure::Broken(e) => write!(f, "broken answer: {e}"),
            Failure::ShortBody => write!(f, "short body"),
            Failure::Status(s) => write!(f, "status {s}"),
        }
    }
}

fn broken(e: std::io::Error) -> Failure {
    if e.kind() == std::io::ErrorKind::UnexpectedEof {
        Failure::ShortBody
    } else {
        Failure::Broken(e.to_string())
    }
}

/// The head of an answer.
pub struct Head {
    pub status: u16,
    /// The server will close the connection after this answer.
    close: bool,
}

/// One keep-alive connection.
pub struct Conn {
    io: BufReader<TcpStream>,
    line: String,
}

/// Longest status or header line accepted.
const MAX_LINE: usize = 16 * 1024;

impl Conn {
    pub async fn connect(addr: SocketAddr) -> std::io::Result<Conn> {
        let stream = TcpStream::connect(addr).await?;
        stream.set_nodelay(true)?;
        Ok(Conn {
            io: BufReader::with_capacity(64 * 1024, stream),
            line: String::new(),
        })
    }

    /// One line without its CRLF into `self.line`; `Ok(false)` at the end of the stream.
    async fn read_line(&mut self) -> Result<bool, Failure> {
        self.line.clear();
        let n = (&mut self.io)
            .take(MAX_LINE as u64)
            .read_line(&mut self.line)
            .await
            .map_err(broken)?;
        if n == 0 {
            return Ok(false);
        }
        if !self.line.ends_with('\n') {
            return Err(Failure::Broken(format!(
                "a line over {MAX_LINE} bytes or cut short"
            )));
        }
        let trimmed = self.line.trim_end_matches(['\r', '\n']).len();
        self.line.truncate(trimmed);
        Ok(true)
    }

    /// Sends `req` and reads the whole answer, its body into `body`.
    pub async fn get(&mut self, req: &[u8], body: &mut Vec<u8>) -> Result<Head, Failure> {
        self.io
            .get_mut()
            .write_all(req)
            .await
            .map_err(|_| Failure::Closed)?;
        if !self.read_line().await? {
            return Err(Failure::Closed);
        }
        let mut parts = self.line.splitn(3, ' ');
        let version = parts.next().unwrap_or("");
        let status: u16 = parts
            .next()
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| Failure::Broken(format!("status line {:?}", self.line)))?;
        let mut close = version == "HTTP/1.0";
        let mut length: Option<usize> = None;
        let mut chunked = false;
        loop {
            if !self.read_line().await? {
                return Err(Failure::Broken("end of stream in the headers".into()));
            }
            if self.line.is_empty() {
                break;
            }
            let Some((name, value)) = self.line.split_once(':') else {
                return Err(Failure::Broken(format!("header {:?}", self.line)));
            };
            let value = value.trim();
            if name.eq_ignore_ascii_case("content-length") {
                length = Some(
                    value
                        .parse()
                        .map_err(|_| Failure::Broken(format!("Content-Length {value:?}")))?,
                );
            } else if name.eq_ignore_ascii_case("transfer-encoding") {
                chunked = value.to_ascii_lowercase().contains("chunked");
            } else if name.eq_ignore_ascii_case("connection") {
                close = value.eq_ignore_ascii_case("close");
            }
        }
        body.clear();
        if chunked {
            self.read_chunked(body).await?;
        } else if let Some(n) = length {
            body.resize(n, 0);
            self.io.read_exact(body).await.map_err(broken)?;
        } else if !(status == 204 || status == 304 || (100..200).contains(&status)) {
            // Neither length nor chunks: the body runs to the end of the stream.
            self.io.read_to_end(body).await.map_err(broken)?;
            close = true;
        }
        Ok(Head { status, close })
    }

    async fn read_chunked(&mut self, body: &mut Vec<u8>) -> Result<(), Failure> {
        loop {
            if !self.read_line().await? {
                return Err(Failure::ShortBody);
            }
            let size = self.line.split(';').next().unwrap_or("").trim();
            let size = usize::from_str_radix(size, 16)
                .map_err(|_| Failure::Broken(format!("chunk size {size:?}")))?;
            if size == 0 {
                // Trailers up to the empty line.
                loop {
                    if !self.read_line().await? {
                        return Err(Failure::ShortBody);
                    }
                    if self.line.is_empty() {
                        return Ok(());
                    }
                }
            }
            let at = body.len();
            body.resize(at + size, 0);
            self.io.read_exact(&mut body[at..]).await.map_err(broken)?;
            let mut crlf = [0u8; 2];
            self.io.read_exact(&mut crlf).await.map_err(broken)?;
            if &crlf != b"\r\n" {
                return Err(Failure::Broken("no CRLF after a chunk".into()));
            }
        }
    }
}

/// Sends `req` on `conn` (opened when there is none), opening a new connection and
/// sending again once when a kept-alive one turns out closed. Leaves `conn` empty when
/// the connection cannot be used again.
pub async fn send(
    conn: &mut Option<Conn>,
    addr: SocketAddr,
    req: &[u8],
    body: &mut Vec<u8>,
) -> Result<(), Failure> {
    loop {
        let reused = conn.is_some();
        let c = match conn {
            Some(c) => c,
            None => conn.insert(Conn::connect(addr).await.map_err(Failure::Connect)?),
        };
        match c.get(req, body).await {
            Ok(head) => {
                if head.close {
                    *conn = None;
                }
                return if head.status == 200 {
                    Ok(())
                } else {
                    Err(Failure::Status(head.status))
                };
            }
            Err(Failure::Closed) if reused => *conn = None,
            Err(e) => {
                *conn = None;
                return Err(e);
            }
        }
    }
}

/// Fetches `path` once on a fresh connection and parses its JSON.
pub async fn get_json(addr: SocketAddr, path: &str) -> Result<serde_json::Value> {
    let mut c = Conn::connect(addr).await?;
    let mut body = Vec::new();
    let r = c
        .get(&request(addr, path), &mut body)
        .await
        .map_err(|e| anyhow!("GET {path}: {e}"))?;
    ensure!(
        r.status == 200,
        "GET {path}: status {} ({})",
        r.status,
        String::from_utf8_lossy(&body[..body.len().min(300)])
    );
    serde_json::from_slice(&body).with_context(|| format!("GET {path}: not JSON"))
}
