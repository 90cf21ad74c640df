//! Value parsers for the flags that take a number in a range or a file of a kind: a value out
//! of range is a usage error (exit status 2) naming the flag, which clap adds to the reason
//! given here.

use std::path::PathBuf;

fn number(text: &str) -> Result<f64, String> {
    text.trim().parse::<f64>().map_err(|_| format!("`{text}` is not a number"))
}

fn finite(text: &str) -> Result<f64, String> {
    let v = number(text)?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("{v} is not a finite number"))
    }
}

/// A time at or after 0 s.
pub fn time_s(text: &str) -> Result<f64, String> {
    let v = finite(text)?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err(format!("must be a time at or after 0 s, got {v}"))
    }
}

/// A positive number of seconds.
pub fn positive_seconds(text: &str) -> Result<f64, String> {
    let v = finite(text)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(format!("must be a positive number of seconds, got {v}"))
    }
}

/// A picture rate, Hz: positive and at most 60.
pub fn positive_rate(text: &str) -> Result<f64, String> {
    let v = finite(text)?;
    if v > 0.0 && v <= 60.0 {
        Ok(v)
    } else {
        Err(format!("must be a rate above 0 and at most 60 Hz, got {v}"))
    }
}

/// The AR.Drone's land deadline: beyond the 0.3 s hover deadline.
pub fn land_after_s(text: &str) -> Result<f64, String> {
    let v = finite(text)?;
    if v > 0.3 {
        Ok(v)
    } else {
        Err(format!("must be more than the 0.3 s hover deadline, got {v}"))
    }
}

/// Whose external poses to take: `HOST` (any port) or `HOST:PORT`.
pub fn pose_from(text: &str) -> Result<link::ardrone::client::PoseFrom, String> {
    use link::ardrone::client::PoseFrom;
    let t = text.trim();
    if let Ok(addr) = t.parse::<std::net::SocketAddr>() {
        return Ok(PoseFrom::Exactly(addr));
    }
    t.parse::<std::net::IpAddr>()
        .map(PoseFrom::Host)
        .map_err(|_| format!("`{text}` is not an address (HOST or HOST:PORT, numeric: 192.168.1.20:9000)"))
}

/// A MAVLink connection string (`udpin:0.0.0.0:14550`, `udpout:HOST:PORT`, `tcpout:HOST:PORT`,
/// `serial:DEVICE:BAUD`).
pub fn mavlink_address(text: &str) -> Result<link::mavlink::address::Address, String> {
    text.parse()
}

/// A MAVLink target: `SYS` or `SYS:COMP`, each 1 to 255.
pub fn target(text: &str) -> Result<(u8, Option<u8>), String> {
    let id = |t: &str, what: &str| match t.trim().parse::<u8>() {
        Ok(0) | Err(_) => Err(format!("`{t}` is not a {what} id (1 to 255)")),
        Ok(v) => Ok(v),
    };
    match text.split_once(':') {
        Some((system, component)) => Ok((id(system, "system")?, Some(id(component, "component")?))),
        None => Ok((id(text, "system")?, None)),
    }
}

/// A MAVLink 2 signing key from FILE, as QGroundControl and MAVProxy users keep one: the file
/// holds either the 32-byte key as 64 hex digits, or a passphrase (any other text, surrounding
/// white space trimmed), whose SHA-256 is the key, as MAVProxy's `signing setup PASSPHRASE` and
/// QGroundControl derive it.
pub fn signing_key_file(text: &str) -> Result<[u8; 32], String> {
    let contents = std::fs::read_to_string(text).map_err(|e| format!("cannot read the key file `{text}`: {e}"))?;
    signing_key(contents.trim()).map_err(|e| format!("`{text}`: {e}"))
}

/// A signing key from a key file's text: 64 hex digits, or a passphrase hashed with SHA-256.
pub fn signing_key(text: &str) -> Result<[u8; 32], String> {
    if text.is_empty() {
        return Err("the key file is empty (write 64 hex digits or a passphrase in it)".into());
    }
    if text.len() == 64 && text.bytes().all(|b| b.is_ascii_hexdigit()) {
        let mut key = [0u8; 32];
        for (i, byte) in key.iter_mut().enumerate() {
            *byte = u8::from_str_radix(&text[2 * i..2 * i + 2], 16).map_err(|e| e.to_string())?;
        }
        return Ok(key);
    }
    use sha2::Digest as _;
    Ok(sha2::Sha256::digest(text.as_bytes()).into())
}

/// A voxel edge: 1 mm to 10 m.
pub fn voxel_m(text: &str) -> Result<f64, String> {
    let v = finite(text)?;
    if (0.001..=10.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("a voxel edge must lie in [0.001, 10] m, got {v}"))
    }
}

/// A probability.
pub fn probability(text: &str) -> Result<f64, String> {
    let v = finite(text)?;
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("a probability must lie in [0, 1], got {v}"))
    }
}

/// A non-negative number of milliseconds.
pub fn milliseconds(text: &str) -> Result<f64, String> {
    let v = finite(text)?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err(format!("must be a non-negative number of milliseconds, got {v}"))
    }
}

/// A picture or window edge: 1 to 16384 pixels.
pub fn pixels(text: &str) -> Result<u32, String> {
    match text.trim().parse::<u32>() {
        Ok(v) if (1..=16384).contains(&v) => Ok(v),
        Ok(v) => Err(format!("must lie in [1, 16384] pixels, got {v}")),
        Err(_) => Err(format!("`{text}` is not a whole number of pixels")),
    }
}

/// A count of one or more.
pub fn count(text: &str) -> Result<u64, String> {
    match text.trim().parse::<u64>() {
        Ok(v) if v >= 1 => Ok(v),
        Ok(v) => Err(format!("must be at least 1, got {v}")),
        Err(_) => Err(format!("`{text}` is not a whole number")),
    }
}

/// A thread count of one or more.
pub fn threads(text: &str) -> Result<usize, String> {
    count(text).and_then(|n| usize::try_from(n).map_err(|e| e.to_string()))
}

/// An OctoMap file: `.bt` or `.ot`.
pub fn octomap_file(text: &str) -> Result<PathBuf, String> {
    let path = PathBuf::from(text);
    match path.extension().and_then(|e| e.to_str()) {
        Some("bt" | "ot") => Ok(path),
        _ => Err(format!("{text}: the map file must end in .bt or .ot")),
    }
}

/// `KEY=VALUE`.
pub fn key_value(text: &str) -> Result<(String, String), String> {
    let (key, value) = text.split_once('=').ok_or_else(|| format!("{text}: expected KEY=VALUE"))?;
    let key = key.trim();
    if key.is_empty() {
        return Err(format!("{text}: the key is empty"));
    }
    Ok((key.to_owned(), value.trim().to_owned()))
}

/// `KEY=NUMBER` for an `[assist]` key that takes a number.
pub fn assist_number(text: &str) -> Result<(String, f64), String> {
    let (key, value) = key_value(text)?;
    let value = finite(&value).map_err(|e| format!("{text}: {e}"))?;
    let mut table = toml::Table::new();
    table.insert(key.clone(), toml::Value::Float(value));
    toml::Value::Table(table)
        .try_into::<assist::AssistConfig>()
        .map_err(|e| format!("{text}: not a numeric [assist] key ({})", e.message().trim()))?;
    Ok((key, value))
}

/// `K/N`: the K-th of N shards.
pub fn shard(text: &str) -> Result<crate::bench::safety::Shard, String> {
    text.parse()
}

/// Where the live view listens: `IP:PORT` (`[::1]:PORT` for IPv6) or `localhost:PORT`. A name
/// other than `localhost` is refused rather than looked up, so the address bound is the one
/// written.
pub fn live_address(text: &str) -> Result<std::net::SocketAddr, String> {
    let text = text.trim();
    if let Ok(address) = text.parse::<std::net::SocketAddr>() {
        return Ok(address);
    }
    if let Some(port) = text.strip_prefix("localhost:") {
        let port = port.parse::<u16>().map_err(|_| format!("`{port}` is not a port (0 to 65535)"))?;
        return Ok(std::net::SocketAddr::from(([127, 0, 0, 1], port)));
    }
    Err(format!("`{text}` is not HOST:PORT with an IP address (127.0.0.1:8765, [::1]:8765, 0.0.0.0:8765)"))
}

/// A playback speed: more than 0, at most 1000 times real time.
pub fn speed(text: &str) -> Result<f64, String> {
    let v = finite(text)?;
    if v > 0.0 && v <= 1000.0 {
        Ok(v)
    } else {
        Err(format!("a speed must lie in (0, 1000] times real time, got {v}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn live_addresses_are_ip_and_port_or_localhost() {
        assert_eq!(live_address("127.0.0.1:8765"), Ok(std::net::SocketAddr::from(([127, 0, 0, 1], 8765))));
        assert_eq!(live_address("localhost:9000"), Ok(std::net::SocketAddr::from(([127, 0, 0, 1], 9000))));
        assert!(live_address("[::1]:8765").unwrap().ip().is_loopback());
        assert!(live_address("example.com:8765").unwrap_err().contains("not HOST:PORT"));
        assert!(live_address("localhost:99999").unwrap_err().contains("not a port"));
        assert_eq!(speed("2"), Ok(2.0));
        assert!(speed("0").is_err() && speed("inf").is_err());
    }

    #[test]
    fn assist_numbers_name_a_numeric_key() {
        assert_eq!(assist_number("cbf_gamma_per_s=2"), Ok(("cbf_gamma_per_s".to_owned(), 2.0)));
        assert!(assist_number("cbf_gama=2").unwrap_err().contains("not a numeric [assist] key"));
        assert!(assist_number("hazard_memory=1").is_err(), "a switch is not a number");
        assert!(assist_number("cbf_gamma_per_s=fast").unwrap_err().contains("not a number"));
    }

    #[test]
    fn signing_keys_are_hex_or_a_passphrase_hashed_as_mavproxy_does() {
        let hex = "00".repeat(31) + "ff";
        assert_eq!(signing_key(&hex).unwrap()[31], 0xff);
        // sha256("secret"), as `hashlib.sha256(b"secret").digest()` gives it.
        let key = signing_key("secret").unwrap();
        assert_eq!(key[..4], [0x2b, 0xb8, 0x0d, 0x53]);
        assert!(signing_key("").is_err());
        assert!(signing_key_file("/nonexistent/key").unwrap_err().contains("cannot read the key file"));
    }

    #[test]
    fn ranges_hold_and_say_why() {
        assert_eq!(time_s("0"), Ok(0.0));
        assert!(time_s("-1").unwrap_err().contains("at or after 0 s"));
        assert!(time_s("nan").is_err());
        assert!(voxel_m("0").unwrap_err().contains("[0.001, 10]"));
        assert!(pixels("0").is_err() && pixels("640").is_ok());
        assert!(count("0").is_err() && count("3") == Ok(3));
        assert!(probability("1.5").unwrap_err().contains("a probability must lie in [0, 1]"));
        assert!(octomap_file("x.png").is_err() && octomap_file("x.bt").is_ok());
        assert_eq!(key_value("safety_distance_m = 0.5"), Ok(("safety_distance_m".into(), "0.5".into())));
        assert!(key_value("nothing").is_err());
    }
}
