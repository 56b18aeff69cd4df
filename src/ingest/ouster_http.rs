//! Ouster HTTP API client (FW >= 2.x, `/api/v1/sensor/...`): fetch the metadata JSON and
//! post configuration. Blocking (ureq): used at start-up and on reconfiguration, never from
//! the receive or processing loops. The JSON is parsed by `twinfuse_ouster::SensorInfo`.

use std::net::Ipv6Addr;
use std::time::Duration;

const METADATA: &str = "/api/v1/sensor/metadata";
const CONFIG: &str = "/api/v1/sensor/config";
/// Error bodies longer than this are cut in error messages.
const BODY_IN_ERROR: usize = 300;

/// Configuration keys to change; only the keys that are set are sent.
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct OusterConfigRequest {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub udp_dest: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub udp_port_lidar: Option<u16>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub udp_port_imu: Option<u16>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lidar_mode: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub timestamp_mode: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub udp_profile_lidar: Option<String>,
}

impl OusterConfigRequest {
    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }

    /// The JSON body: an object of the set keys.
    pub fn to_json(&self) -> String {
        // Serialising a struct of strings and integers cannot fail.
        serde_json::to_string(self).unwrap_or_else(|_| "{}".to_owned())
    }
}

#[derive(Debug, thiserror::Error)]
pub enum HttpError {
    #[error("sensor {sensor}: {method} {endpoint}: {source}")]
    Request {
        sensor: String,
        method: &'static str,
        endpoint: &'static str,
        #[source]
        source: Box<ureq::Error>,
    },
    #[error("sensor {sensor}: {method} {endpoint}: HTTP {status}: {body}")]
    Status {
        sensor: String,
        method: &'static str,
        endpoint: &'static str,
        status: u16,
        body: String,
    },
}

/// A client for one sensor's HTTP API.
pub struct OusterHttp {
    sensor: String,
    base: String,
    agent: ureq::Agent,
}

impl OusterHttp {
    /// `host`: a name, an IPv4/IPv6 address, optionally with `:port`, or an `http://` URL.
    /// `timeout` bounds each whole request.
    pub fn new(host: &str, timeout: Duration) -> Self {
        let host = host.trim().trim_end_matches('/');
        let base = if host.starts_with("http://") || host.starts_with("https://") {
            host.to_owned()
        } else if host.parse::<Ipv6Addr>().is_ok() {
            format!("http://[{host}]")
        } else {
            format!("http://{host}")
        };
        let agent = ureq::Agent::config_builder()
            .timeout_global(Some(timeout))
            .http_status_as_error(false)
            .build()
            .into();
        Self {
            sensor: host.to_owned(),
            base,
            agent,
        }
    }

    /// The sensor address as given (used in errors).
    pub fn sensor(&self) -> &str {
        &self.sensor
    }

    /// GET /api/v1/sensor/metadata: the metadata JSON text.
    pub fn fetch_metadata(&self) -> Result<String, HttpError> {
        let url = format!("{}{METADATA}", self.base);
        let response = self.agent.get(&url).call();
        self.finish("GET", METADATA, response)
    }

    /// POST /api/v1/sensor/config with the set keys (the sensor reinitialises), then the
    /// metadata fetched again. With no key set nothing is posted.
    pub fn configure(&self, request: &OusterConfigRequest) -> Result<String, HttpError> {
        if !request.is_empty() {
            let url = format!("{}{CONFIG}", self.base);
            let response = self
                .agent
                .post(&url)
                .header("Content-Type", "application/json")
                .send(request.to_json());
            self.finish("POST", CONFIG, response)?;
        }
        self.fetch_metadata()
    }

    fn finish(
        &self,
        method: &'static str,
        endpoint: &'static str,
        response: Result<ureq::http::Response<ureq::Body>, ureq::Error>,
    ) -> Result<String, HttpError> {
        let failed = |source| HttpError::Request {
            sensor: self.sensor.clone(),
            method,
            endpoint,
            source: Box::new(source),
        };
        let mut response = response.map_err(failed)?;
        let status = response.status().as_u16();
        let body = response.body_mut().read_to_string().map_err(failed)?;
        if (200..300).contains(&status) {
            return Ok(body);
        }
        let mut body = body;
        if body.len() > BODY_IN_ERROR {
            let cut = (0..=BODY_IN_ERROR)
                .rev()
                .find(|i| body.is_char_boundary(*i))
                .unwrap_or(0);
            body.truncate(cut);
            body.push_str("...");
        }
        Err(HttpError::Status {
            sensor: self.sensor.clone(),
            method,
            endpoint,
            status,
            body,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_set_keys_are_sent() {
        let r = OusterConfigRequest {
            udp_dest: Some("192.168.1.5".into()),
            udp_port_lidar: Some(7502),
            ..Default::default()
        };
        let v: serde_json::Value = serde_json::from_str(&r.to_json()).unwrap();
        assert_eq!(
            v,
            serde_json::json!({"udp_dest": "192.168.1.5", "udp_port_lidar": 7502})
        );
        assert!(OusterConfigRequest::default().is_empty());
        assert_eq!(OusterConfigRequest::default().to_json(), "{}");
    }

    #[test]
    fn host_forms() {
        let t = Duration::from_secs(1);
        assert_eq!(OusterHttp::new("os-1.local", t).base, "http://os-1.local");
        assert_eq!(OusterHttp::new("fe80::1", t).base, "http://[fe80::1]");
        assert_eq!(
            OusterHttp::new("http://10.0.0.2:80/", t).base,
            "http://10.0.0.2:80"
        );
    }

    #[test]
    fn unreachable_sensor_names_address_and_endpoint() {
        // A port that was just free: the connection is refused at once.
        let addr = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap();
        let c = OusterHttp::new(&addr.to_string(), Duration::from_secs(2));
        let e = c.fetch_metadata().unwrap_err().to_string();
        assert!(e.contains(&addr.to_string()) && e.contains(METADATA), "{e}");
    }
}
