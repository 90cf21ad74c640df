//! MAVLink connection strings as QGroundControl, MAVSDK and MAVProxy users write them.
//! `udpin:ADDR:PORT` listens (what PX4 SITL and most telemetry bridges send to; the default is
//! `udpin:0.0.0.0:14550`), `udpout:HOST:PORT` sends to a vehicle that listens, `tcpout:HOST:PORT`
//! connects to a TCP server (ArduPilot SITL's 5760), `serial:DEVICE:BAUD` opens a radio or a
//! flight controller's USB port. `Display` writes the same string back.

use std::net::SocketAddr;
use std::str::FromStr;

/// Where the link talks to its vehicle.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Address {
    /// Listen for datagrams on this address; reply to whoever the vehicle is.
    UdpIn(SocketAddr),
    /// Send datagrams to this address.
    UdpOut(SocketAddr),
    /// Connect to a TCP server.
    TcpOut(SocketAddr),
    /// A serial device at a baud rate.
    Serial {
        /// The device, `/dev/ttyUSB0`.
        device: String,
        /// Bits per second.
        baud: u32,
    },
}

impl Default for Address {
    fn default() -> Self {
        Self::UdpIn(SocketAddr::from(([0, 0, 0, 0], 14550)))
    }
}

/// Baud rates serial MAVLink links use.
const BAUDS: [u32; 9] = [9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600, 1500000];

impl FromStr for Address {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let (scheme, rest) = text.split_once(':').ok_or_else(|| {
            format!("`{text}`: expected udpin:ADDR:PORT, udpout:HOST:PORT, tcpout:HOST:PORT or serial:DEVICE:BAUD")
        })?;
        let socket = |rest: &str| {
            rest.parse::<SocketAddr>().map_err(|_| {
                format!("`{text}`: `{rest}` is not an IP address and port (for example 127.0.0.1:14550 or [::1]:14550)")
            })
        };
        match scheme {
            "udpin" => Ok(Self::UdpIn(socket(rest)?)),
            "udpout" | "udp" => Ok(Self::UdpOut(socket(rest)?)),
            "tcpout" | "tcp" => Ok(Self::TcpOut(socket(rest)?)),
            "serial" => {
                let (device, baud) =
                    rest.rsplit_once(':').ok_or_else(|| format!("`{text}`: expected serial:DEVICE:BAUD"))?;
                let baud: u32 = baud.parse().map_err(|_| format!("`{text}`: baud `{baud}` is not a whole number"))?;
                if !BAUDS.contains(&baud) {
                    return Err(format!("`{text}`: baud {baud} is not one of {BAUDS:?}"));
                }
                if device.is_empty() {
                    return Err(format!("`{text}`: the device is empty"));
                }
                Ok(Self::Serial { device: device.to_owned(), baud })
            }
            other => Err(format!("`{text}`: unknown scheme `{other}` (udpin, udpout, tcpout or serial)")),
        }
    }
}

impl std::fmt::Display for Address {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::UdpIn(a) => write!(f, "udpin:{a}"),
            Self::UdpOut(a) => write!(f, "udpout:{a}"),
            Self::TcpOut(a) => write!(f, "tcpout:{a}"),
            Self::Serial { device, baud } => write!(f, "serial:{device}:{baud}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_strings_ground_station_users_write_parse_and_print_back() {
        assert_eq!(Address::default().to_string(), "udpin:0.0.0.0:14550");
        for text in [
            "udpin:0.0.0.0:14550",
            "udpout:127.0.0.1:14555",
            "tcpout:127.0.0.1:5760",
            "udpin:[::1]:14550",
            "serial:/dev/ttyUSB0:57600",
        ] {
            let address: Address = text.parse().unwrap();
            assert_eq!(address.to_string(), text);
        }
        assert_eq!("udp:127.0.0.1:14550".parse::<Address>().unwrap(), "udpout:127.0.0.1:14550".parse().unwrap());
        assert_eq!(
            "serial:/dev/serial/by-id/usb-Holybro:115200".parse::<Address>().unwrap(),
            Address::Serial { device: "/dev/serial/by-id/usb-Holybro".into(), baud: 115200 }
        );
    }

    #[test]
    fn bad_strings_say_what_is_wrong() {
        let error = |text: &str| text.parse::<Address>().unwrap_err();
        assert!(error("14550").contains("expected udpin"));
        assert!(error("udpin:localhost:14550").contains("not an IP address and port"));
        assert!(error("udpin:0.0.0.0").contains("not an IP address and port"));
        assert!(error("quic:1.2.3.4:5").contains("unknown scheme `quic`"));
        assert!(error("serial:/dev/ttyUSB0:12345").contains("baud 12345"));
        assert!(error("serial:/dev/ttyUSB0").contains("serial:DEVICE:BAUD"));
    }
}
