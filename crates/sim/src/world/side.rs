//! Right and left: the [`Side`] of a leg, and [`Feet`], a value per foot indexed by it.

use std::ops::{Index, IndexMut};

use serde::Serialize;

/// Which leg. The right hip is at -y, the left at +y.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Side {
    Right,
    Left,
}

impl Side {
    /// Both sides, right first.
    pub const BOTH: [Side; 2] = [Side::Right, Side::Left];

    /// -1 for the right leg, +1 for the left.
    pub fn lateral_sign(self) -> f64 {
        match self {
            Side::Right => -1.0,
            Side::Left => 1.0,
        }
    }

    /// The other leg.
    pub fn other(self) -> Side {
        match self {
            Side::Right => Side::Left,
            Side::Left => Side::Right,
        }
    }
}

/// One value per foot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct Feet<T> {
    pub right: T,
    pub left: T,
}

impl<T> Feet<T> {
    /// The pair of `f(Side::Right)` and `f(Side::Left)`.
    pub fn from_fn(mut f: impl FnMut(Side) -> T) -> Feet<T> {
        Feet {
            right: f(Side::Right),
            left: f(Side::Left),
        }
    }

    /// Both values mapped by `f`.
    pub fn map<U>(self, mut f: impl FnMut(T) -> U) -> Feet<U> {
        Feet {
            right: f(self.right),
            left: f(self.left),
        }
    }

    /// `(side, value)`, right first.
    pub fn iter(&self) -> impl Iterator<Item = (Side, &T)> {
        [(Side::Right, &self.right), (Side::Left, &self.left)].into_iter()
    }

    /// `(side, value)` mutably, right first.
    pub fn iter_mut(&mut self) -> impl Iterator<Item = (Side, &mut T)> {
        [(Side::Right, &mut self.right), (Side::Left, &mut self.left)].into_iter()
    }
}

impl<T: Copy + std::ops::Add<Output = T>> Feet<T> {
    /// `right + left`.
    pub fn sum(&self) -> T {
        self.right + self.left
    }
}

impl<T> Index<Side> for Feet<T> {
    type Output = T;
    fn index(&self, side: Side) -> &T {
        match side {
            Side::Right => &self.right,
            Side::Left => &self.left,
        }
    }
}

impl<T> IndexMut<Side> for Feet<T> {
    fn index_mut(&mut self, side: Side) -> &mut T {
        match side {
            Side::Right => &mut self.right,
            Side::Left => &mut self.left,
        }
    }
}
