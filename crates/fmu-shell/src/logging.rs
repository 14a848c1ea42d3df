//! Logging of one instance: the importer's sink, the switch of
//! `fmi2SetDebugLogging`/`fmi3SetDebugLogging` and the categories of the
//! model description, by position.

use crate::{Log, Status};

/// The category that stands for all the others (FMI 3.0 §2.4.5 names it).
const LOG_ALL: &str = "logAll";

/// Where an instance's messages go, and which of them.
pub struct Logger {
    sink: Box<dyn Log>,
    on: bool,
    /// One bit per category of `names`.
    chosen: u64,
    names: &'static [&'static str],
}

impl std::fmt::Debug for Logger {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Logger").field("on", &self.on).field("chosen", &self.chosen).finish()
    }
}

impl Logger {
    /// All categories chosen; `on` as the importer asked at instantiation.
    pub fn new(sink: Box<dyn Log>, on: bool, names: &'static [&'static str]) -> Logger {
        assert!(names.len() <= 64, "at most 64 log categories");
        Logger { sink, on, chosen: Self::all(names), names }
    }

    fn all(names: &[&str]) -> u64 {
        match names.len() {
            64 => u64::MAX,
            n => (1 << n) - 1,
        }
    }

    /// Whether messages of the category at `index` are wanted.
    #[inline]
    pub fn enabled(&self, index: usize) -> bool {
        self.on && self.chosen & (1 << index) != 0
    }

    /// Logs through the importer, if the category is on. Errors, discards
    /// and warnings are always logged: an importer must learn why a call
    /// failed.
    pub fn log(&self, status: Status, index: usize, message: &str) {
        let always = matches!(status, Status::Warning | Status::Discard | Status::Error | Status::Fatal);
        if always || self.enabled(index) {
            self.sink.log(status, self.names[index], message);
        }
    }

    /// The importer's switch; unknown categories are ignored with a warning
    /// logged at `warning` (the index of the warnings' category) under the
    /// name of `function`.
    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str], function: &str, warning: usize) -> Status {
        let mut chosen = 0;
        let mut status = Status::Ok;
        for name in categories {
            if *name == LOG_ALL {
                chosen = Self::all(self.names);
            } else if let Some(i) = self.names.iter().position(|c| c == name) {
                chosen |= 1 << i;
            } else {
                // A tool may send its own standard list: ignore what is not ours.
                status = Status::Warning;
                let message = format!(
                    "{function}: unknown log category {name:?} is ignored; the categories are {:?}",
                    self.names
                );
                self.log(Status::Warning, warning, &message);
            }
        }
        // FMI 2.0 §2.1.5: on with no categories is everything; on with
        // categories is exactly those; off with categories turns those off.
        match (on, categories.is_empty()) {
            (true, true) => self.chosen = Self::all(self.names),
            (true, false) => self.chosen = chosen,
            (false, true) => {}
            (false, false) => self.chosen &= !chosen,
        }
        self.on = on || (!categories.is_empty() && self.on);
        status
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::RefCell;
    use std::rc::Rc;

    struct Record(Rc<RefCell<Vec<String>>>);
    impl Log for Record {
        fn log(&self, _status: Status, category: &str, _message: &str) {
            self.0.borrow_mut().push(category.to_owned());
        }
    }

    #[test]
    fn categories_follow_fmi_2_rules() {
        const NAMES: &[&str] = &["a", "b", "c"];
        let seen = Rc::new(RefCell::new(Vec::new()));
        let mut logger = Logger::new(Box::new(Record(seen.clone())), false, NAMES);
        assert!(!(0..3).any(|i| logger.enabled(i)));
        assert_eq!(logger.set_debug_logging(true, &[], "f", 1), Status::Ok);
        assert!((0..3).all(|i| logger.enabled(i)));
        assert_eq!(logger.set_debug_logging(true, &["b"], "f", 1), Status::Ok);
        assert_eq!((0..3).map(|i| logger.enabled(i)).collect::<Vec<_>>(), [false, true, false]);
        assert_eq!(logger.set_debug_logging(false, &["b"], "f", 1), Status::Ok);
        assert!(!logger.enabled(1));
        assert_eq!(logger.set_debug_logging(true, &["logAll", "x"], "f", 1), Status::Warning);
        assert!((0..3).all(|i| logger.enabled(i)));
        assert_eq!(*seen.borrow(), ["b"]);
    }
}
