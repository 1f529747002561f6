//! Where the MAVLink link goes: the `mavlink.url` forms (`udpin:`, `udpout:`, `serial:`), parsed
//! without opening anything, so the config can be validated before the link exists.
use crate::error::{Result, RuntimeError};

/// Where the MAVLink link goes.
#[derive(Clone, Debug, PartialEq)]
pub enum LinkUrl {
    /// `udpin:HOST:PORT` (bind, reply to the last sender) / `udpout:HOST:PORT` (send there).
    Udp { bind: bool, addr: String },
    /// `serial:DEVICE:BAUD`.
    Serial { device: String, baud: u32 },
}

/// Parse `udpin:HOST:PORT`, `udpout:HOST:PORT` or `serial:DEVICE:BAUD`.
pub fn parse_url(url: &str) -> Result<LinkUrl> {
    let bad = || RuntimeError::Mavlink(format!("`{url}`: expected udpin:HOST:PORT, udpout:HOST:PORT or serial:DEVICE:BAUD (e.g. serial:/dev/ttyACM0:921600)"));
    let (scheme, addr) = url.split_once(':').ok_or_else(bad)?;
    if scheme == "serial" {
        let (device, baud) = addr.rsplit_once(':').ok_or_else(bad)?;
        return match baud.parse::<u32>() {
            Ok(b) if b > 0 && !device.is_empty() => Ok(LinkUrl::Serial { device: device.to_string(), baud: b }),
            _ => Err(bad()),
        };
    }
    let bind = match scheme {
        "udpin" => true,
        "udpout" => false,
        _ => return Err(bad()),
    };
    let (host, port) = addr.rsplit_once(':').ok_or_else(bad)?;
    if host.is_empty() || port.parse::<u16>().is_err() {
        return Err(bad());
    }
    Ok(LinkUrl::Udp { bind, addr: addr.to_string() })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn urls() {
        assert!(parse_url("udpin:0.0.0.0:14540").is_ok());
        assert!(parse_url("udpout:127.0.0.1:14580").is_ok());
        assert!(parse_url("tcpin:0.0.0.0:1").is_err());
        assert!(parse_url("udpin:0.0.0.0").is_err());
        assert!(parse_url("udpin::5").is_err());
        assert_eq!(parse_url("serial:/dev/ttyACM0:921600").unwrap(), LinkUrl::Serial { device: "/dev/ttyACM0".into(), baud: 921600 });
        for bad in ["serial:/dev/ttyACM0", "serial::921600", "serial:/dev/ttyS0:0", "serial:/dev/ttyS0:fast"] {
            assert!(parse_url(bad).unwrap_err().to_string().contains("serial:DEVICE:BAUD"), "{bad}");
        }
    }
}
