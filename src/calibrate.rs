//! `hexapodd --serial PORT calibrate`: find each servo's centre pulse and direction with the
//! robot on a stand, one servo at a time, from typed commands; save the calibration as TOML.
//!
//! Commands (one per line): `+` / `-` move the centre by 10 µs, `++` / `--` by 50 µs, `t` tests
//! the direction (0.3 rad positive and back: a positive coxa angle swings the leg forward on the
//! left side, a positive femur angle lifts it), `r` reverses the direction, `n` / `p` go to the
//! next / previous servo, `s` saves and quits, `q` quits without saving.

use std::io::BufRead;
use std::path::Path;
use std::time::Duration;

use anyhow::{Context, Result};
use hexapod_driver::{Servos, Ssc32, open_port};
use hexapod_kinematics::{Joint, LegId};

pub fn calibrate(
    port: &str,
    mut servos: Servos,
    out: &Path,
    input: impl BufRead,
    mut say: impl FnMut(&str),
) -> Result<bool> {
    let timeout = Duration::from_millis(100);
    let mut board = Ssc32::new(open_port(port, servos.config.baud, timeout)?, port, timeout);
    let version = board.version()?;
    say(&format!(
        "{port}: {version}; every servo at its centre pulse"
    ));
    let mut cfg = servos.config.clone();
    let send_all = |board: &mut Ssc32<_>, servos: &Servos| -> Result<()> {
        let mut pulses = [(0u8, 0u16); 18];
        servos.pulses(&[[0.0; 3]; 6], &mut pulses);
        board.resend_all();
        board.move_servos(&pulses, Some(500))?;
        Ok(())
    };
    send_all(&mut board, &servos)?;
    let mut k = 0usize;
    let describe = |servos: &Servos, k: usize| {
        let (leg, j) = (LegId::ALL[k / 3], k % 3);
        let l = servos.leg(leg);
        format!(
            "{leg} {}: channel {}, centre {:.0} µs, direction {:+}",
            Joint::ALL[j].name(),
            l.channels[j],
            l.center_us[j],
            l.direction[j]
        )
    };
    say(&describe(&servos, k));
    for line in input.lines() {
        let line = line.context("reading commands")?;
        let (leg, j) = (LegId::ALL[k / 3], k % 3);
        let entry = cfg
            .legs
            .get_mut(leg.name())
            .context("the calibration lacks a leg")?;
        match line.trim() {
            "+" => entry.center_us[j] += 10.0,
            "-" => entry.center_us[j] -= 10.0,
            "++" => entry.center_us[j] += 50.0,
            "--" => entry.center_us[j] -= 50.0,
            "r" => entry.direction[j] = -entry.direction[j],
            "n" => k = (k + 1) % 18,
            "p" => k = (k + 17) % 18,
            "t" => {
                let mut q = [[0.0; 3]; 6];
                q[leg.index()][j] = 0.3;
                let mut pulses = [(0u8, 0u16); 18];
                servos.pulses(&q, &mut pulses);
                board.move_servos(&pulses, Some(300))?;
                std::thread::sleep(Duration::from_millis(600));
                send_all(&mut board, &servos)?;
            }
            "s" => {
                std::fs::write(out, servos.to_toml())
                    .with_context(|| format!("{}: cannot write the calibration", out.display()))?;
                say(&format!("saved {}", out.display()));
                return Ok(true);
            }
            "q" => return Ok(false),
            "" => {}
            other => {
                say(&format!("unknown command {other:?}: + - ++ -- t r n p s q"));
                continue;
            }
        }
        // Validate every change (a centre outside the limits is refused, not sent).
        match Servos::new(cfg.clone(), "calibration") {
            Ok(s) => {
                servos = s;
                let l = servos.leg(leg);
                let p = servos.pulse(leg, j, 0.0);
                board.move_servos(&[(l.channels[j], p.us)], Some(200))?;
            }
            Err(e) => {
                say(&format!("refused: {e}"));
                cfg = servos.config.clone();
            }
        }
        say(&describe(&servos, k));
    }
    Ok(false)
}
