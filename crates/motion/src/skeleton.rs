use std::collections::HashSet;

use crate::{MotionError, Vec3};

/// One joint of a [`Skeleton`].
#[derive(Debug, Clone, PartialEq)]
pub struct SkeletonJoint {
    pub name: String,
    /// Index of the parent joint; `None` for a root. Always smaller than this joint's index.
    pub parent: Option<usize>,
    /// Translation from the parent joint in the parent's frame at rest, metres.
    pub rest_offset: Vec3,
    /// A BVH `End Site` (a tip with no rotation of its own), kept so tips such as toes and head tops
    /// are known to later stages.
    pub is_end_site: bool,
}

/// A tree of named joints, stored parents-first.
#[derive(Debug, Clone, PartialEq)]
pub struct Skeleton {
    joints: Vec<SkeletonJoint>,
}

impl Skeleton {
    /// Checks that every parent precedes its child and that names are unique.
    pub fn new(joints: Vec<SkeletonJoint>) -> Result<Self, MotionError> {
        let mut seen = HashSet::new();
        for (index, joint) in joints.iter().enumerate() {
            if let Some(parent) = joint.parent
                && parent >= index
            {
                return Err(MotionError::ParentOrder { index, name: joint.name.clone(), parent });
            }
            if !seen.insert(joint.name.as_str()) {
                return Err(MotionError::DuplicateName(joint.name.clone()));
            }
        }
        Ok(Self { joints })
    }

    pub fn joints(&self) -> &[SkeletonJoint] {
        &self.joints
    }

    pub fn len(&self) -> usize {
        self.joints.len()
    }

    pub fn is_empty(&self) -> bool {
        self.joints.is_empty()
    }

    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.joints.iter().map(|j| j.name.as_str())
    }

    /// Indices of the children of `index`.
    pub fn children(&self, index: usize) -> impl Iterator<Item = usize> + '_ {
        self.joints.iter().enumerate().filter(move |(_, j)| j.parent == Some(index)).map(|(i, _)| i)
    }
}
