//! Teleoperation: keyboard and gamepad input turned into gait commands and body posture.
//!
//! [`Teleop`] is a state machine with no I/O: input events go in ([`Teleop::handle`]), and
//! once per control period [`Teleop::tick`] says what the loop does — walk with a gait command
//! and a body offset, hold, stand down after an emergency stop, or quit. The keyboard drives by
//! increments (a terminal reports key presses, not releases); a gamepad's sticks set the
//! velocities directly. Both go through the gait generator, whose stride, foot-speed, joint-speed
//! and posture rate limits keep any input, however jerky, from making a foot jump.
//!
//! Safety: an input source that reports itself lost, or that stops sending its heartbeat for
//! longer than the watchdog time (one control period by default), halts the robot at the next
//! tick: the loop holds the joints where they are, so the robot is stopped within two control
//! periods of the loss. A halt is left only by an explicit resume (Enter or the gamepad's
//! Start) from a live source; with no source left for `give_up_s`, the robot stands down and
//! the run ends.

use hexapod_gait::{BodyOffset, Pattern};
use hexapod_kinematics::nalgebra::Vector3;
use hexapod_kinematics::{GaitCommand, LegId};

/// A key, as the terminal reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Key {
    Char(char),
    Up,
    Down,
    Left,
    Right,
    Enter,
    Esc,
    Tab,
    CtrlC,
}

/// A gamepad stick axis, −1…1; +y is up (forward), +x right.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    LeftX,
    LeftY,
    RightX,
    RightY,
}

/// A gamepad button (the south/east/west/north face buttons: A/B/X/Y on an Xbox pad).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Button {
    South,
    East,
    West,
    North,
    Start,
    Select,
    LeftBumper,
    RightBumper,
    DPadUp,
    DPadDown,
    DPadLeft,
    DPadRight,
}

/// Where input comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    Keyboard,
    Gamepad,
}

impl Source {
    pub fn name(self) -> &'static str {
        match self {
            Source::Keyboard => "keyboard",
            Source::Gamepad => "gamepad",
        }
    }
    fn index(self) -> usize {
        self as usize
    }
}

/// One input event.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Input {
    Key(Key),
    Axis(Axis, f64),
    /// A button pressed (true) or released.
    Button(Button, bool),
    /// A source appeared (a gamepad plugged in, the terminal opened).
    Connected(Source),
    /// A source is gone (the gamepad unplugged, the terminal closed).
    Lost(Source),
    /// A source's heartbeat: it is alive and being read.
    Alive(Source),
}

/// Teleoperation settings, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TeleopConfig {
    /// Largest walking speed, m/s, and turn rate, rad/s.
    pub max_speed_m_s: f64,
    pub max_turn_rad_s: f64,
    /// Keyboard increments: speed (m/s), turn rate (rad/s), body height and shift (m), tilt
    /// (rad).
    pub speed_step_m_s: f64,
    pub turn_step_rad_s: f64,
    pub shift_step_m: f64,
    pub tilt_step_rad: f64,
    /// Largest body offset asked for: translation per axis (m) and tilt (rad). The gait's
    /// posture limits scale back what the feet cannot follow.
    pub max_shift_m: f64,
    pub max_tilt_rad: f64,
    /// How far sitting lowers the body, m (scaled back to what the legs reach).
    pub sit_drop_m: f64,
    /// A source silent this long is lost, s.
    pub watchdog_s: f64,
    /// Stick dead zone.
    pub dead_zone: f64,
    /// Halted with no input source left for this long, s: stand down and end the run.
    pub give_up_s: f64,
}

impl TeleopConfig {
    /// Defaults for a control period of `period_s`.
    pub fn for_period(period_s: f64) -> Self {
        Self {
            max_speed_m_s: 0.12,
            max_turn_rad_s: 0.6,
            speed_step_m_s: 0.02,
            turn_step_rad_s: 0.1,
            shift_step_m: 0.005,
            tilt_step_rad: 0.02,
            max_shift_m: 0.06,
            max_tilt_rad: 0.35,
            sit_drop_m: 0.12,
            watchdog_s: period_s,
            dead_zone: 0.12,
            give_up_s: 5.0,
        }
    }
}

/// What the loop does this period.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    /// Walk with the command and hold the body offset.
    Run,
    /// Hold every joint where it is (a lost input source), until resumed.
    Halt(String),
    /// Emergency stop: stand down and free the servos; the run ends.
    EStop,
    /// Stand down and end the run.
    Quit,
}

/// One period's output.
#[derive(Debug, Clone, PartialEq)]
pub struct TeleopOutput {
    pub action: Action,
    pub gait: GaitCommand,
    pub body: BodyOffset,
    /// A pattern switch asked for this period.
    pub pattern: Option<Pattern>,
    /// A leg lift (Some(leg)) or lowering (None) asked for this period.
    pub lift: Option<Option<LegId>>,
}

/// The gait patterns the keys 1, 2, 3 select.
pub const PATTERNS: [&str; 3] = ["tripod", "ripple", "wave"];

/// The help overlay.
pub const HELP: &str = "\
keyboard                               gamepad
  w / s    faster forward / backward     left stick   walk
  a / d    faster left / right           right stick  turn (x), pitch (y)
  q / e    turn left / right             d-pad        height (up/down), roll
  space    stop walking                  A (south)    stand / sit
  r / f    body up / down                B (east)     emergency stop
  arrows   pitch (up/down), roll         X (west)     next gait pattern
  z / c    body yaw left / right         Y (north)    lift / lower the leg
  i k j l  body forward/back/left/right  bumpers      select the leg
  b        body back to neutral          select       body to neutral
  1 2 3    tripod / ripple / wave        start        resume after a halt
  tab      select the next leg
  g        lift / lower the selected leg
  enter    stand / sit; resume after a halt
  x, esc   emergency stop
  h, ?     show / hide this help
  Q, ctrl-c  stand down and quit";

/// The teleoperation state machine.
#[derive(Debug, Clone)]
pub struct Teleop {
    cfg: TeleopConfig,
    /// Walking velocity in the body frame (m/s) and turn rate (rad/s).
    vx: f64,
    vy: f64,
    turn: f64,
    body: BodyOffset,
    sitting: bool,
    pattern: usize,
    pattern_changed: bool,
    leg: LegId,
    lifted: bool,
    lift_changed: bool,
    halted: Option<String>,
    halted_since: f64,
    estop: bool,
    quit: bool,
    pub help: bool,
    /// Per source: connected, and the time of its last sign of life.
    connected: [bool; 2],
    last_seen: [f64; 2],
    now: f64,
    events: u64,
}

impl Teleop {
    /// Standing still, help shown, no source connected yet.
    pub fn new(cfg: TeleopConfig) -> Self {
        Self {
            cfg,
            vx: 0.0,
            vy: 0.0,
            turn: 0.0,
            body: BodyOffset::ZERO,
            sitting: false,
            pattern: 0,
            pattern_changed: false,
            leg: LegId::L1,
            lifted: false,
            lift_changed: false,
            halted: None,
            halted_since: 0.0,
            estop: false,
            quit: false,
            help: true,
            connected: [false; 2],
            last_seen: [0.0; 2],
            now: 0.0,
            events: 0,
        }
    }

    pub fn config(&self) -> &TeleopConfig {
        &self.cfg
    }
    pub fn pattern_name(&self) -> &'static str {
        PATTERNS[self.pattern]
    }
    pub fn halted(&self) -> Option<&str> {
        self.halted.as_deref()
    }
    pub fn events(&self) -> u64 {
        self.events
    }

    fn stop_walking(&mut self) {
        (self.vx, self.vy, self.turn) = (0.0, 0.0, 0.0);
    }

    fn clamp(&mut self) {
        let v = (self.vx * self.vx + self.vy * self.vy).sqrt();
        if v > self.cfg.max_speed_m_s {
            self.vx *= self.cfg.max_speed_m_s / v;
            self.vy *= self.cfg.max_speed_m_s / v;
        }
        self.turn = self
            .turn
            .clamp(-self.cfg.max_turn_rad_s, self.cfg.max_turn_rad_s);
        let (s, a) = (self.cfg.max_shift_m, self.cfg.max_tilt_rad);
        let t = &mut self.body.translation;
        t.x = t.x.clamp(-s, s);
        t.y = t.y.clamp(-s, s);
        t.z = t.z.clamp(-s, s);
        self.body.roll = self.body.roll.clamp(-a, a);
        self.body.pitch = self.body.pitch.clamp(-a, a);
        self.body.yaw = self.body.yaw.clamp(-a, a);
    }

    fn resume(&mut self, from: Source) {
        if self.halted.is_some() && self.connected[from.index()] {
            self.halted = None;
            self.stop_walking();
        }
    }

    fn cycle_leg(&mut self, by: isize) {
        if self.lifted {
            return;
        }
        let i = (self.leg.index() as isize + by).rem_euclid(6) as usize;
        self.leg = LegId::ALL[i];
    }

    fn toggle_lift(&mut self) {
        self.lifted = !self.lifted;
        self.lift_changed = true;
        if self.lifted {
            self.stop_walking();
        }
    }

    /// Feed one input event, received at `now_s` on the loop's clock.
    pub fn handle(&mut self, input: Input, now_s: f64) {
        self.events += 1;
        self.now = self.now.max(now_s);
        let source = match input {
            Input::Key(_) => Source::Keyboard,
            Input::Axis(..) | Input::Button(..) => Source::Gamepad,
            Input::Connected(s) | Input::Lost(s) | Input::Alive(s) => s,
        };
        match input {
            Input::Lost(s) => {
                self.connected[s.index()] = false;
                self.halt(format!("{} lost", s.name()));
                return;
            }
            Input::Connected(s) => {
                self.connected[s.index()] = true;
                self.last_seen[s.index()] = now_s;
                return;
            }
            _ => {}
        }
        // Any event is a sign of life (and connects a source that did not announce itself).
        self.connected[source.index()] = true;
        self.last_seen[source.index()] = now_s;
        let c = self.cfg;
        match input {
            Input::Key(k) => self.key(k, &c),
            Input::Axis(axis, value) => {
                let v = if value.is_finite() {
                    value.clamp(-1.0, 1.0)
                } else {
                    0.0
                };
                let v = if v.abs() < c.dead_zone { 0.0 } else { v };
                if self.halted.is_some() || self.sitting || self.lifted {
                    return;
                }
                match axis {
                    Axis::LeftY => self.vx = v * c.max_speed_m_s,
                    Axis::LeftX => self.vy = -v * c.max_speed_m_s,
                    Axis::RightX => self.turn = -v * c.max_turn_rad_s,
                    Axis::RightY => self.body.pitch = -v * c.max_tilt_rad,
                }
            }
            Input::Button(b, true) => self.button(b, &c),
            _ => {}
        }
        self.clamp();
    }

    fn key(&mut self, k: Key, c: &TeleopConfig) {
        let walking_allowed = self.halted.is_none() && !self.sitting && !self.lifted;
        match k {
            Key::Char('x') | Key::Esc => self.estop = true,
            Key::Char('Q') | Key::CtrlC => self.quit = true,
            Key::Char('h') | Key::Char('?') => self.help = !self.help,
            Key::Enter if self.halted.is_some() => self.resume(Source::Keyboard),
            _ if self.halted.is_some() => {}
            Key::Char(' ') => self.stop_walking(),
            Key::Char('w') if walking_allowed => self.vx += c.speed_step_m_s,
            Key::Char('s') if walking_allowed => self.vx -= c.speed_step_m_s,
            Key::Char('a') if walking_allowed => self.vy += c.speed_step_m_s,
            Key::Char('d') if walking_allowed => self.vy -= c.speed_step_m_s,
            Key::Char('q') if walking_allowed => self.turn += c.turn_step_rad_s,
            Key::Char('e') if walking_allowed => self.turn -= c.turn_step_rad_s,
            Key::Char('r') => self.body.translation.z += c.shift_step_m,
            Key::Char('f') => self.body.translation.z -= c.shift_step_m,
            Key::Char('i') => self.body.translation.x += c.shift_step_m,
            Key::Char('k') => self.body.translation.x -= c.shift_step_m,
            Key::Char('j') => self.body.translation.y += c.shift_step_m,
            Key::Char('l') => self.body.translation.y -= c.shift_step_m,
            Key::Up => self.body.pitch -= c.tilt_step_rad,
            Key::Down => self.body.pitch += c.tilt_step_rad,
            Key::Left => self.body.roll -= c.tilt_step_rad,
            Key::Right => self.body.roll += c.tilt_step_rad,
            Key::Char('z') => self.body.yaw += c.tilt_step_rad,
            Key::Char('c') => self.body.yaw -= c.tilt_step_rad,
            Key::Char('b') => self.body = BodyOffset::ZERO,
            Key::Char(d @ '1'..='3') => {
                self.pattern = d as usize - '1' as usize;
                self.pattern_changed = true;
            }
            Key::Tab => self.cycle_leg(1),
            Key::Char('g') if !self.sitting => self.toggle_lift(),
            Key::Enter => self.toggle_sit(),
            _ => {}
        }
    }

    fn button(&mut self, b: Button, c: &TeleopConfig) {
        match b {
            Button::East => self.estop = true,
            Button::Start if self.halted.is_some() => self.resume(Source::Gamepad),
            _ if self.halted.is_some() => {}
            Button::South => self.toggle_sit(),
            Button::West => {
                self.pattern = (self.pattern + 1) % PATTERNS.len();
                self.pattern_changed = true;
            }
            Button::North if !self.sitting => self.toggle_lift(),
            Button::LeftBumper => self.cycle_leg(-1),
            Button::RightBumper => self.cycle_leg(1),
            Button::Select => self.body = BodyOffset::ZERO,
            Button::DPadUp => self.body.translation.z += c.shift_step_m,
            Button::DPadDown => self.body.translation.z -= c.shift_step_m,
            Button::DPadLeft => self.body.roll -= c.tilt_step_rad,
            Button::DPadRight => self.body.roll += c.tilt_step_rad,
            _ => {}
        }
    }

    fn toggle_sit(&mut self) {
        if self.lifted {
            return;
        }
        self.sitting = !self.sitting;
        self.stop_walking();
    }

    fn halt(&mut self, why: String) {
        if self.halted.is_none() {
            self.halted = Some(why);
            self.halted_since = self.now;
        }
        self.stop_walking();
    }

    /// This period's output, at `now_s` on the loop's clock; `stance_s` is the current gait's
    /// stance duration (duty × cycle), which turns velocities into strides per step.
    pub fn tick(&mut self, now_s: f64, stance_s: f64) -> TeleopOutput {
        self.now = now_s;
        for s in [Source::Keyboard, Source::Gamepad] {
            let i = s.index();
            if self.connected[i] && now_s - self.last_seen[i] > self.cfg.watchdog_s {
                self.connected[i] = false;
                self.halt(format!(
                    "{} silent for {:.0} ms",
                    s.name(),
                    (now_s - self.last_seen[i]) * 1e3
                ));
            }
        }
        let abandoned = self.halted.is_some()
            && !self.connected.iter().any(|c| *c)
            && now_s - self.halted_since >= self.cfg.give_up_s;
        let action = if self.estop {
            Action::EStop
        } else if self.quit || abandoned {
            Action::Quit
        } else if let Some(why) = &self.halted {
            Action::Halt(why.clone())
        } else {
            Action::Run
        };
        let speed = (self.vx * self.vx + self.vy * self.vy).sqrt();
        let gait = GaitCommand {
            step_length: speed * stance_s,
            direction: if speed > 0.0 {
                self.vy.atan2(self.vx)
            } else {
                0.0
            },
            rotation: self.turn * stance_s,
        };
        let mut body = self.body;
        if self.sitting {
            body.translation = Vector3::new(0.0, 0.0, -self.cfg.sit_drop_m);
            (body.roll, body.pitch, body.yaw) = (0.0, 0.0, 0.0);
        }
        let pattern = std::mem::take(&mut self.pattern_changed)
            .then(|| Pattern::named(PATTERNS[self.pattern]).ok())
            .flatten();
        let lift =
            std::mem::take(&mut self.lift_changed).then_some(self.lifted.then_some(self.leg));
        TeleopOutput {
            action,
            gait,
            body,
            pattern,
            lift,
        }
    }

    /// The lift toggle was refused (the robot was walking): forget it.
    pub fn lift_refused(&mut self) {
        self.lifted = false;
    }

    /// A status line for the terminal.
    pub fn status(&self) -> String {
        let b = &self.body;
        format!(
            "v ({:+.2}, {:+.2}) m/s  turn {:+.2} rad/s  body z {:+.3} m  roll {:+.2} pitch {:+.2} yaw {:+.2}  {}  leg {}{}{}",
            self.vx,
            self.vy,
            self.turn,
            b.translation.z,
            b.roll,
            b.pitch,
            b.yaw,
            self.pattern_name(),
            self.leg,
            if self.lifted { " (up)" } else { "" },
            if self.sitting { "  sitting" } else { "" },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hexapod_gait::{GaitConfig, Generator};
    use hexapod_kinematics::Robot;

    const P: f64 = 0.02;
    const STANCE: f64 = 0.5;

    fn teleop() -> Teleop {
        let mut t = Teleop::new(TeleopConfig::for_period(P));
        t.handle(Input::Connected(Source::Keyboard), 0.0);
        t
    }

    fn keys(t: &mut Teleop, ks: &[Key], now: f64) {
        for k in ks {
            t.handle(Input::Key(*k), now);
        }
    }

    #[test]
    fn keys_set_speed_direction_and_turn() {
        let mut t = teleop();
        keys(
            &mut t,
            &[Key::Char('w'), Key::Char('w'), Key::Char('a')],
            0.0,
        );
        let o = t.tick(0.01, STANCE);
        assert_eq!(o.action, Action::Run);
        // 0.04 m/s forward and 0.02 m/s left: the stride per 0.5 s stance phase.
        assert!((o.gait.step_length - 0.02f64.hypot(0.04) * STANCE).abs() < 1e-12);
        assert!((o.gait.direction - 0.02f64.atan2(0.04)).abs() < 1e-12);
        keys(
            &mut t,
            &[Key::Char('q'), Key::Char('q'), Key::Char('e')],
            0.01,
        );
        let o = t.tick(0.015, STANCE);
        assert!((o.gait.rotation - 0.1 * STANCE).abs() < 1e-12);
        keys(&mut t, &[Key::Char(' ')], 0.015);
        let o = t.tick(0.02, STANCE);
        assert_eq!(o.gait, GaitCommand::STOP);
        // Backwards and right.
        keys(&mut t, &[Key::Char('s'), Key::Char('d')], 0.02);
        let o = t.tick(0.025, STANCE);
        assert!((o.gait.direction + 0.75 * std::f64::consts::PI).abs() < 1e-12);
    }

    #[test]
    fn speed_and_turn_are_clamped() {
        let mut t = teleop();
        keys(&mut t, &[Key::Char('w'); 40], 0.0);
        keys(&mut t, &[Key::Char('q'); 40], 0.0);
        let o = t.tick(0.01, STANCE);
        let c = t.config();
        assert!((o.gait.step_length - c.max_speed_m_s * STANCE).abs() < 1e-12);
        assert!((o.gait.rotation - c.max_turn_rad_s * STANCE).abs() < 1e-12);
    }

    #[test]
    fn body_keys_move_height_tilt_shift_and_yaw() {
        let mut t = teleop();
        keys(
            &mut t,
            &[
                Key::Char('r'),
                Key::Char('r'),
                Key::Up,
                Key::Right,
                Key::Right,
                Key::Char('z'),
                Key::Char('i'),
                Key::Char('j'),
                Key::Char('j'),
            ],
            0.0,
        );
        let b = t.tick(0.01, STANCE).body;
        assert!((b.translation - Vector3::new(0.005, 0.01, 0.01)).norm() < 1e-12);
        assert!((b.pitch + 0.02).abs() < 1e-12);
        assert!((b.roll - 0.04).abs() < 1e-12);
        assert!((b.yaw - 0.02).abs() < 1e-12);
        keys(&mut t, &[Key::Char('b')], 0.01);
        assert_eq!(t.tick(0.015, STANCE).body, BodyOffset::ZERO);
    }

    #[test]
    fn patterns_sit_lift_help_estop_and_quit() {
        let mut t = teleop();
        keys(&mut t, &[Key::Char('3')], 0.0);
        let o = t.tick(0.005, STANCE);
        assert_eq!(o.pattern, Some(Pattern::named("wave").unwrap()));
        assert_eq!(t.tick(0.01, STANCE).pattern, None, "a switch is sent once");
        keys(&mut t, &[Key::Tab, Key::Tab, Key::Char('g')], 0.01);
        assert_eq!(t.tick(0.015, STANCE).lift, Some(Some(LegId::L3)));
        // While a leg is up the robot does not walk, and the leg selection stays.
        keys(&mut t, &[Key::Char('w'), Key::Tab], 0.015);
        let o = t.tick(0.02, STANCE);
        assert_eq!(o.gait, GaitCommand::STOP);
        keys(&mut t, &[Key::Char('g')], 0.02);
        assert_eq!(t.tick(0.025, STANCE).lift, Some(None));
        keys(&mut t, &[Key::Enter, Key::Char('w')], 0.025);
        let o = t.tick(0.03, STANCE);
        assert_eq!(o.gait, GaitCommand::STOP, "no walking while sitting");
        assert!(o.body.translation.z < -0.1);
        keys(&mut t, &[Key::Enter], 0.03);
        assert_eq!(t.tick(0.035, STANCE).body, BodyOffset::ZERO);
        assert!(t.help);
        keys(&mut t, &[Key::Char('h')], 0.035);
        assert!(!t.help);
        let mut e = t.clone();
        keys(&mut e, &[Key::Esc], 0.04);
        assert_eq!(e.tick(0.04, STANCE).action, Action::EStop);
        keys(&mut t, &[Key::CtrlC], 0.04);
        assert_eq!(t.tick(0.04, STANCE).action, Action::Quit);
    }

    #[test]
    fn the_gamepad_sticks_set_velocity_with_a_dead_zone() {
        let mut t = Teleop::new(TeleopConfig::for_period(P));
        t.handle(Input::Axis(Axis::LeftY, 0.5), 0.0);
        t.handle(Input::Axis(Axis::LeftX, 0.05), 0.0);
        t.handle(Input::Axis(Axis::RightX, -1.0), 0.0);
        let o = t.tick(0.01, STANCE);
        let c = *t.config();
        assert!((o.gait.step_length - 0.5 * c.max_speed_m_s * STANCE).abs() < 1e-12);
        assert_eq!(o.gait.direction, 0.0, "x inside the dead zone");
        assert!((o.gait.rotation - c.max_turn_rad_s * STANCE).abs() < 1e-12);
        t.handle(Input::Axis(Axis::LeftY, f64::NAN), 0.01);
        assert_eq!(t.tick(0.015, STANCE).gait.step_length, 0.0);
        t.handle(Input::Button(Button::East, true), 0.015);
        assert_eq!(t.tick(0.02, STANCE).action, Action::EStop);
    }

    #[test]
    fn a_lost_source_halts_at_the_next_tick_and_only_an_explicit_resume_frees_it() {
        let mut t = teleop();
        keys(&mut t, &[Key::Char('w')], 0.0);
        t.handle(Input::Lost(Source::Keyboard), 0.01);
        let o = t.tick(0.02, STANCE);
        assert!(matches!(o.action, Action::Halt(ref w) if w.contains("keyboard lost")));
        assert_eq!(o.gait, GaitCommand::STOP);
        // Keys from a terminal that comes back do not move it...
        t.handle(Input::Connected(Source::Keyboard), 0.03);
        keys(&mut t, &[Key::Char('w')], 0.03);
        assert!(matches!(t.tick(0.04, STANCE).action, Action::Halt(_)));
        // ...until Enter resumes, standing still.
        keys(&mut t, &[Key::Enter], 0.04);
        let o = t.tick(0.05, STANCE);
        assert_eq!(o.action, Action::Run);
        assert_eq!(o.gait, GaitCommand::STOP);
    }

    #[test]
    fn with_every_source_gone_the_run_ends_after_the_grace_time() {
        let mut t = teleop();
        t.handle(Input::Lost(Source::Keyboard), 1.0);
        assert!(matches!(t.tick(1.01, STANCE).action, Action::Halt(_)));
        assert!(matches!(t.tick(5.99, STANCE).action, Action::Halt(_)));
        assert_eq!(t.tick(6.0, STANCE).action, Action::Quit);
        // A gamepad still there keeps the robot halted, waiting for a resume.
        let mut t = teleop();
        t.handle(Input::Connected(Source::Gamepad), 0.0);
        t.handle(Input::Lost(Source::Keyboard), 1.0);
        for k in 0..400 {
            let now = 1.0 + k as f64 * P;
            t.handle(Input::Alive(Source::Gamepad), now);
            assert!(matches!(t.tick(now, STANCE).action, Action::Halt(_)));
        }
        t.handle(Input::Button(Button::Start, true), 9.0);
        assert_eq!(t.tick(9.0, STANCE).action, Action::Run);
    }

    #[test]
    fn a_silent_source_trips_the_watchdog_within_two_periods() {
        let mut t = teleop();
        keys(&mut t, &[Key::Char('w')], 0.0);
        for k in 1..=10 {
            let now = k as f64 * P;
            t.handle(Input::Alive(Source::Keyboard), now);
            assert_eq!(t.tick(now, STANCE).action, Action::Run);
        }
        // The last heartbeat at 0.20 s: by the tick at 0.24 s the robot is halted.
        let mut halted_at = None;
        for k in 11..=14 {
            let now = k as f64 * P;
            if matches!(t.tick(now + 1e-6, STANCE).action, Action::Halt(_)) {
                halted_at.get_or_insert(now);
            }
        }
        let h = halted_at.expect("never halted");
        assert!(h <= 0.20 + 2.0 * P + 1e-9, "halted at {h}");
    }

    #[test]
    fn jerky_stick_input_never_makes_a_foot_jump() {
        let robot = Robot::seed();
        let cfg = GaitConfig::default_gait();
        let mut g = Generator::new(&robot, &cfg).unwrap();
        let mut t = Teleop::new(TeleopConfig::for_period(P));
        let stance = g.pattern().duty * g.period();
        let mut prev = g.output().clone();
        for k in 0..1000 {
            let now = k as f64 * P;
            // Full stick one way, then the other, every tick; turning and tilting too.
            let s = if k % 2 == 0 { 1.0 } else { -1.0 };
            t.handle(Input::Axis(Axis::LeftY, s), now);
            t.handle(Input::Axis(Axis::LeftX, -s), now);
            t.handle(Input::Axis(Axis::RightX, s), now);
            t.handle(Input::Axis(Axis::RightY, -s), now);
            let o = t.tick(now, stance);
            g.set_body(o.body);
            let out = g.step(&o.gait, P).unwrap();
            for leg in 0..6 {
                let d = (out.feet[leg] - prev.feet[leg]).norm();
                assert!(
                    d <= cfg.max_foot_speed_m_s * P + 1e-9,
                    "tick {k} leg {leg}: {d} m"
                );
                for j in 0..3 {
                    let dq = (out.joints[leg][j] - prev.joints[leg][j]).abs();
                    assert!(
                        dq <= cfg.max_joint_speed_rad_s * P * 1.001 + 1e-9,
                        "tick {k}: {dq} rad"
                    );
                }
            }
            prev = out.clone();
        }
    }
}
