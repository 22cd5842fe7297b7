//! The pipeline's stages by name, and failure injection for the tests.
//!
//! Every stage of `egomap run` calls [`Faults::check`] once per item it handles. In a normal
//! build [`Faults`] is an empty struct and the check is an inlined `Ok(())`; only the tests
//! (`cfg(test)`, or the `fault-injection` feature for the tests of the crates using this one) get a fault plan that makes a chosen stage fail (or panic) at a
//! chosen item, or simulates Ctrl-C after a chosen frame. So the production path carries no
//! switch a user could trip, and the tests exercise the very code that runs in production.

use std::fmt;

/// A stage of the pipeline, as error messages name it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// Video decoding (the reader) and the fan-out of frames to the other stages.
    Decoder,
    /// Motion segmentation (Lucas–Kanade zoom, visits and transitions).
    Motion,
    /// Feature extraction and quantisation to bags of words.
    Quantiser,
    /// The probabilistic map (localisation and learning).
    Map,
    /// Writing outputs: intermediate files and CSVs.
    Writer,
}

impl fmt::Display for Stage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Stage::Decoder => "decoder",
            Stage::Motion => "motion",
            Stage::Quantiser => "quantiser",
            Stage::Map => "map",
            Stage::Writer => "writer",
        })
    }
}

/// An error in one stage: the stage and the cause.
#[derive(Debug)]
pub struct StageError {
    /// The stage that failed.
    pub stage: Stage,
    /// Why.
    pub cause: Box<crate::Error>,
}

impl fmt::Display for StageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} stage failed: {}",
            self.stage,
            crate::error::chain_text(&*self.cause)
        )
    }
}

impl std::error::Error for StageError {}

impl StageError {
    /// `cause` in `stage`.
    pub fn new(stage: Stage, cause: impl Into<crate::Error>) -> Self {
        StageError {
            stage,
            cause: Box::new(cause.into()),
        }
    }
}

/// Failure injection: nothing in a normal build.
#[cfg(not(any(test, feature = "fault-injection")))]
#[derive(Clone, Debug, Default)]
pub struct Faults;

#[cfg(not(any(test, feature = "fault-injection")))]
impl Faults {
    /// No faults.
    pub fn none() -> Self {
        Faults
    }

    /// Always fine outside the tests.
    #[inline(always)]
    pub fn check(&self, _stage: Stage, _item: u64) -> Result<(), StageError> {
        Ok(())
    }

    /// Never interrupts outside the tests.
    #[inline(always)]
    pub fn interrupt(&self, _decoded: u64) -> bool {
        false
    }
}

/// Failure injection: a test's fault plan.
#[cfg(any(test, feature = "fault-injection"))]
#[derive(Clone, Debug, Default)]
pub struct Faults {
    /// Fail this stage at this item (0-based: frames for decoder and motion, observations
    /// for quantiser and map, CSV rows for the writer).
    pub fail: Option<(Stage, u64)>,
    /// Panic instead of returning an error.
    pub panic: bool,
    /// Behave as if Ctrl-C came after this many decoded frames.
    pub interrupt_at: Option<u64>,
}

#[cfg(any(test, feature = "fault-injection"))]
impl Faults {
    /// No faults.
    pub fn none() -> Self {
        Faults::default()
    }

    /// A failure of `stage` at `item`.
    pub fn fail(stage: Stage, item: u64) -> Self {
        Faults {
            fail: Some((stage, item)),
            ..Faults::default()
        }
    }

    /// The injected failure, if this is its stage and item.
    pub fn check(&self, stage: Stage, item: u64) -> Result<(), StageError> {
        if self.fail == Some((stage, item)) {
            if self.panic {
                panic!("injected panic in the {stage} stage at item {item}");
            }
            return Err(StageError::new(
                stage,
                crate::error::err!("injected failure at item {item}"),
            ));
        }
        Ok(())
    }

    /// True when the simulated Ctrl-C is due.
    pub fn interrupt(&self, decoded: u64) -> bool {
        self.interrupt_at.is_some_and(|n| decoded >= n)
    }
}
