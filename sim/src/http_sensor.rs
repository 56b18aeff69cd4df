//! A fake Ouster HTTP API for tests and the demo: serves a metadata JSON on 127.0.0.1 and
//! merges `POST /api/v1/sensor/config` bodies into its `config_params`, recording each.
//! Tiny HTTP/1.1 (one request per connection, Content-Length framing); std + serde_json only.

use std::io::{self, BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::Duration;

use serde_json::Value;

const METADATA: &str = "/api/v1/sensor/metadata";
const CONFIG: &str = "/api/v1/sensor/config";
/// Request heads and bodies beyond these are refused (the real API's are far smaller).
const MAX_HEAD: usize = 16 * 1024;
const MAX_BODY: usize = 1024 * 1024;
/// A client that stops sending mid-request is dropped after this.
const CLIENT_TIMEOUT: Duration = Duration::from_secs(5);

struct State {
    /// What GET returns: the text as given until the first post, then the merged JSON.
    served: String,
    metadata: Value,
    posts: Vec<Value>,
}

/// The fake sensor; it stops when dropped.
pub struct FakeOusterHttp {
    addr: SocketAddr,
    state: Arc<Mutex<State>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl FakeOusterHttp {
    /// Serves `metadata_json` (which must be a JSON object) on 127.0.0.1 at a free port.
    pub fn start(metadata_json: String) -> io::Result<FakeOusterHttp> {
        let metadata: Value = serde_json::from_str(&metadata_json)
            .map_err(|e| io::Error::new(io::ErrorKind::InvalidData, e))?;
        if !metadata.is_object() {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                "sensor metadata must be a JSON object",
            ));
        }
        let listener = TcpListener::bind(("127.0.0.1", 0))?;
        let addr = listener.local_addr()?;
        let state = Arc::new(Mutex::new(State {
            served: metadata_json,
            metadata,
            posts: Vec::new(),
        }));
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let (state, stop) = (state.clone(), stop.clone());
            std::thread::Builder::new()
                .name("fake-ouster-http".into())
                .spawn(move || serve(listener, &state, &stop))?
        };
        Ok(FakeOusterHttp {
            addr,
            state,
            stop,
            thread: Some(thread),
        })
    }

    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Every config body posted so far, in order.
    pub fn config_posts(&self) -> Vec<Value> {
        lock(&self.state).posts.clone()
    }

    /// The metadata JSON currently served.
    pub fn metadata(&self) -> String {
        lock(&self.state).served.clone()
    }
}

impl Drop for FakeOusterHttp {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        // Wake the blocking accept; if the connection fails the listener is gone anyway.
        let _ = TcpStream::connect_timeout(&self.addr, Duration::from_secs(1));
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn lock(state: &Mutex<State>) -> std::sync::MutexGuard<'_, State> {
    // A panic while holding the lock cannot leave State half-updated in a harmful way.
    state.lock().unwrap_or_else(PoisonError::into_inner)
}

fn serve(listener: TcpListener, state: &Mutex<State>, stop: &AtomicBool) {
    for stream in listener.incoming() {
        if stop.load(Ordering::SeqCst) {
            return;
        }
        if let Ok(stream) = stream {
            // A broken client only ends its own connection.
            let _ = handle(stream, state);
        }
    }
}

struct Request {
    method: String,
    path: String,
    body: Vec<u8>,
}

fn handle(stream: TcpStream, state: &Mutex<State>) -> io::Result<()> {
    stream.set_read_timeout(Some(CLIENT_TIMEOUT))?;
    stream.set_write_timeout(Some(CLIENT_TIMEOUT))?;
    let mut reader = BufReader::new(stream.try_clone()?);
    let response = match read_request(&mut reader) {
        Ok(req) => respond(&req, state),
        Err(e) if e.kind() == io::ErrorKind::InvalidData => {
            Response::text(400, "Bad Request", &e.to_string())
        }
        Err(e) => return Err(e),
    };
    let mut stream = stream;
    stream.write_all(&response.into_bytes())?;
    stream.flush()
}

fn read_request(reader: &mut impl BufRead) -> io::Result<Request> {
    let bad = |msg: &str| io::Error::new(io::ErrorKind::InvalidData, msg.to_owned());
    let mut head_len = 0;
    let mut lines = Vec::new();
    loop {
        let mut line = String::new();
        let n = reader.by_ref().take(MAX_HEAD as u64).read_line(&mut line)?;
        head_len += n;
        if n == 0 || head_len > MAX_HEAD {
            return Err(bad("request head missing or too long"));
        }
        let line = line.trim_end_matches(['\r', '\n']).to_owned();
        if line.is_empty() {
            break;
        }
        lines.push(line);
    }
    let mut request_line = lines
        .first()
        .ok_or_else(|| bad("no request line"))?
        .split(' ');
    let method = request_line.next().unwrap_or_default().to_owned();
    let target = request_line
        .next()
        .ok_or_else(|| bad("no request target"))?;
    let path = target.split('?').next().unwrap_or_default().to_owned();
    let mut content_length = 0usize;
    for line in &lines[1..] {
        if let Some((name, value)) = line.split_once(':')
            && name.trim().eq_ignore_ascii_case("content-length")
        {
            content_length = value
                .trim()
                .parse()
                .map_err(|_| bad("bad Content-Length"))?;
        }
    }
    if content_length > MAX_BODY {
        return Err(bad("body too large"));
    }
    let mut body = vec![0; content_length];
    reader.read_exact(&mut body)?;
    Ok(Request { method, path, body })
}

struct Response {
    status: u16,
    reason: &'static str,
    content_type: &'static str,
    body: String,
}

impl Response {
    fn text(status: u16, reason: &'static str, body: &str) -> Self {
        Self {
            status,
            reason,
            content_type: "text/plain",
            body: body.to_owned(),
        }
    }

    fn into_bytes(self) -> Vec<u8> {
        let mut head = format!(
            "HTTP/1.1 {} {}\r\nConnection: close\r\n",
            self.status, self.reason
        );
        // 204 carries neither a body nor a Content-Length (RFC 9110 8.6).
        if self.status != 204 {
            head.push_str(&format!(
                "Content-Type: {}\r\nContent-Length: {}\r\n",
                self.content_type,
                self.body.len()
            ));
        }
        head.push_str("\r\n");
        let mut out = head.into_bytes();
        if self.status != 204 {
            out.extend_from_slice(self.body.as_bytes());
        }
        out
    }
}

fn respond(req: &Request, state: &Mutex<State>) -> Response {
    match (req.method.as_str(), req.path.as_str()) {
        ("GET", METADATA) => Response {
            status: 200,
            reason: "OK",
            content_type: "application/json",
            body: lock(state).served.clone(),
        },
        ("POST", CONFIG) => {
            let Ok(Value::Object(changes)) = serde_json::from_slice::<Value>(&req.body) else {
                return Response::text(400, "Bad Request", "config body must be a JSON object");
            };
            let mut st = lock(state);
            let State {
                served,
                metadata,
                posts,
            } = &mut *st;
            let Some(root) = metadata.as_object_mut() else {
                return Response::text(500, "Internal Server Error", "metadata is not an object");
            };
            let params = root
                .entry("config_params")
                .or_insert_with(|| Value::Object(Default::default()));
            if !params.is_object() {
                *params = Value::Object(Default::default());
            }
            if let Value::Object(params) = params {
                for (k, v) in &changes {
                    params.insert(k.clone(), v.clone());
                }
            }
            *served = metadata.to_string();
            posts.push(Value::Object(changes));
            Response::text(204, "No Content", "")
        }
        _ => Response::text(404, "Not Found", "no such endpoint"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn exchange(addr: SocketAddr, request: &str) -> String {
        let mut s = TcpStream::connect(addr).unwrap();
        s.write_all(request.as_bytes()).unwrap();
        let mut out = String::new();
        s.read_to_string(&mut out).unwrap();
        out
    }

    #[test]
    fn serves_merges_and_records() {
        let fake =
            FakeOusterHttp::start(r#"{"config_params":{"udp_port_lidar":7502}}"#.into()).unwrap();
        let got = exchange(fake.addr(), "GET /api/v1/sensor/metadata HTTP/1.1\r\n\r\n");
        assert!(got.starts_with("HTTP/1.1 200 OK"), "{got}");
        assert!(got.ends_with(r#"{"config_params":{"udp_port_lidar":7502}}"#));

        let body = r#"{"udp_port_lidar":7700,"lidar_mode":"512x20"}"#;
        let post = format!(
            "POST /api/v1/sensor/config?reinit=true HTTP/1.1\r\ncontent-length: {}\r\n\r\n{body}",
            body.len()
        );
        assert!(exchange(fake.addr(), &post).starts_with("HTTP/1.1 204"));
        let meta: Value = serde_json::from_str(&fake.metadata()).unwrap();
        assert_eq!(meta["config_params"]["udp_port_lidar"], 7700);
        assert_eq!(meta["config_params"]["lidar_mode"], "512x20");
        assert_eq!(fake.config_posts().len(), 1);

        assert!(exchange(fake.addr(), "GET /nope HTTP/1.1\r\n\r\n").starts_with("HTTP/1.1 404"));
        let bad = "POST /api/v1/sensor/config HTTP/1.1\r\nContent-Length: 3\r\n\r\n[1]";
        assert!(exchange(fake.addr(), bad).starts_with("HTTP/1.1 400"));
        assert_eq!(fake.config_posts().len(), 1);
    }

    #[test]
    fn refuses_non_object_metadata() {
        assert!(FakeOusterHttp::start("[]".into()).is_err());
        assert!(FakeOusterHttp::start("not json".into()).is_err());
    }
}
