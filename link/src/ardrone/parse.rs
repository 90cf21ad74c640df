//! The emulator's side of AT commands: a datagram into numbered commands. Commands end with
//! `\r` (or `\n`, which some clients send); an empty line is skipped; anything malformed is an
//! error for that command naming it, never a panic. REF is taken with or without its base
//! value (node-ar-drone sends bits 8 and 9 alone).

use super::at::AtCommand;
use crate::LinkError;

fn bad(reason: impl Into<String>) -> LinkError {
    LinkError::AtCommand(reason.into())
}

fn int(s: &str, what: &str) -> Result<i32, LinkError> {
    s.trim()
        .parse::<i64>()
        .ok()
        .and_then(|v| i32::try_from(v).ok().or_else(|| u32::try_from(v).ok().map(|u| u as i32)))
        .ok_or_else(|| bad(format!("{what}: `{s}` is not a 32-bit integer")))
}

fn float(s: &str, what: &str) -> Result<f32, LinkError> {
    Ok(f32::from_bits(int(s, what)? as u32))
}

fn string(s: &str, what: &str) -> Result<String, LinkError> {
    let t = s.trim();
    t.strip_prefix('"')
        .and_then(|t| t.strip_suffix('"'))
        .map(str::to_owned)
        .ok_or_else(|| bad(format!("{what}: `{s}` is not a quoted string")))
}

/// Splits the arguments, keeping commas inside quotes.
fn split_args(s: &str) -> Vec<&str> {
    let mut out = Vec::new();
    let (mut start, mut quoted) = (0, false);
    for (i, c) in s.char_indices() {
        match c {
            '"' => quoted = !quoted,
            ',' if !quoted => {
                out.push(&s[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    out.push(&s[start..]);
    out
}

/// One command line without its terminator: its sequence number and the command.
pub fn parse_command(line: &str) -> Result<(u32, AtCommand), LinkError> {
    let body = line
        .strip_prefix("AT*")
        .ok_or_else(|| bad(format!("`{}` does not start with AT*", line.chars().take(40).collect::<String>())))?;
    let (name, rest) = body
        .split_once('=')
        .ok_or_else(|| bad(format!("`{name}` has no `=`", name = body.chars().take(20).collect::<String>())))?;
    let args = split_args(rest);
    let seq = int(args[0], name)? as u32;
    let want = |n: usize| -> Result<(), LinkError> {
        if args.len() == n + 1 {
            Ok(())
        } else {
            Err(bad(format!("{name} takes {n} arguments after the sequence, got {}", args.len() - 1)))
        }
    };
    let command = match name {
        "REF" => {
            want(1)?;
            let bits = int(args[1], "REF")? as u32;
            AtCommand::Ref(bits | super::at::REF_BASE)
        }
        "PCMD" => {
            want(5)?;
            AtCommand::Pcmd {
                flag: int(args[1], "PCMD flag")?,
                roll: float(args[2], "PCMD roll")?,
                pitch: float(args[3], "PCMD pitch")?,
                gaz: float(args[4], "PCMD gaz")?,
                yaw: float(args[5], "PCMD yaw")?,
            }
        }
        "PCMD_MAG" => {
            want(7)?;
            AtCommand::PcmdMag {
                flag: int(args[1], "PCMD_MAG flag")?,
                roll: float(args[2], "PCMD_MAG roll")?,
                pitch: float(args[3], "PCMD_MAG pitch")?,
                gaz: float(args[4], "PCMD_MAG gaz")?,
                yaw: float(args[5], "PCMD_MAG yaw")?,
                psi: float(args[6], "PCMD_MAG psi")?,
                psi_accuracy: float(args[7], "PCMD_MAG psi accuracy")?,
            }
        }
        "FTRIM" => AtCommand::Ftrim,
        "COMWDG" => AtCommand::Comwdg,
        "CONFIG" => {
            want(2)?;
            AtCommand::Config { key: string(args[1], "CONFIG key")?, value: string(args[2], "CONFIG value")? }
        }
        "CONFIG_IDS" => {
            want(3)?;
            AtCommand::ConfigIds {
                session: string(args[1], "CONFIG_IDS session")?,
                user: string(args[2], "CONFIG_IDS user")?,
                application: string(args[3], "CONFIG_IDS application")?,
            }
        }
        "CTRL" => {
            if args.len() < 2 {
                return Err(bad("CTRL needs a mode"));
            }
            AtCommand::Ctrl { mode: int(args[1], "CTRL mode")? }
        }
        other => return Err(bad(format!("unknown command `{}`", other.chars().take(20).collect::<String>()))),
    };
    Ok((seq, command))
}

/// Every command of a datagram, each parsed on its own.
pub fn parse_datagram(bytes: &[u8]) -> Vec<Result<(u32, AtCommand), LinkError>> {
    let text = String::from_utf8_lossy(bytes);
    text.split(['\r', '\n']).filter(|l| !l.trim().is_empty()).map(parse_command).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ardrone::at::AtEncoder;
    use proptest::prelude::*;

    #[test]
    fn what_the_encoder_writes_parses_back() {
        let commands = vec![
            AtCommand::takeoff(),
            AtCommand::Pcmd { flag: 1, roll: -0.8, pitch: 0.5, gaz: 0.75, yaw: 1.0 },
            AtCommand::Config { key: "control:altitude_max".into(), value: "3000".into() },
            AtCommand::ConfigIds {
                session: "0a1b2c3d".into(),
                user: "00000001".into(),
                application: "c0ffee00".into(),
            },
            AtCommand::Comwdg,
            AtCommand::Ctrl { mode: 5 },
            AtCommand::Ftrim,
            AtCommand::land(),
        ];
        let mut e = AtEncoder::default();
        let grams = e.datagrams(&commands);
        let parsed: Vec<(u32, AtCommand)> = grams.iter().flat_map(|g| parse_datagram(g)).map(|r| r.unwrap()).collect();
        assert_eq!(parsed.iter().map(|p| p.0).collect::<Vec<_>>(), (1..=8).collect::<Vec<_>>());
        assert_eq!(parsed.into_iter().map(|p| p.1).collect::<Vec<_>>(), commands);
    }

    #[test]
    fn node_ar_drone_style_ref_and_newlines_are_accepted() {
        let r = parse_datagram(b"AT*REF=1,512\nAT*REF=2,256\n");
        assert_eq!(r[0].as_ref().unwrap().1, AtCommand::takeoff());
        assert_eq!(r[1].as_ref().unwrap().1, AtCommand::emergency());
    }

    #[test]
    fn malformed_commands_are_errors_that_name_them() {
        let r = parse_datagram(b"AT*PCMD=1,0,0\rHELLO\rAT*NOPE=3\rAT*REF=x,1\r");
        assert!(r[0].as_ref().unwrap_err().to_string().contains("PCMD takes 5"));
        assert!(r[1].as_ref().unwrap_err().to_string().contains("AT*"));
        assert!(r[2].as_ref().unwrap_err().to_string().contains("unknown command"));
        assert!(r[3].as_ref().unwrap_err().to_string().contains("REF"));
    }

    proptest! {
        #[test]
        fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
            drop(parse_datagram(&bytes));
        }

        #[test]
        fn arbitrary_text_after_the_prefix_never_panics(tail in "[A-Z_]{0,10}=[-0-9,\"a-z:]{0,60}") {
            drop(parse_datagram(format!("AT*{tail}\r").as_bytes()));
        }
    }
}
