//! Integration tests of the map: behaviour on generated streams, numerics, bad input.

mod behaviour;
mod gen;
mod input;
mod numerics;
mod output;
mod revise;
mod untuned;
mod versions;
