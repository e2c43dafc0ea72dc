//! The sparsity pattern of a matrix with branch-induced sparsity (Featherstone 2008, §6.5):
//! a tree over the indices, checked once, with every index's ancestors listed ahead of time.

use super::CholeskyError;

/// A tree over the indices 0…n−1 given by each index's parent λ(k) < k (`None` for a root),
/// and for each k its ancestors λ(k), λ(λ(k)), … nearest first, packed in one array. The
/// factorisation and the solves walk these lists instead of chasing parents, so the loads of a
/// walk do not wait on one another; the order of the arithmetic is the same. A kinematic tree's
/// mass matrix has this structure with λ the dof parent array (MuJoCo's `dof_parentid`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TreeSparsity {
    /// The ancestors of index k are `ancestors[start[k]..start[k + 1]]` (n + 1 offsets).
    ancestors: Vec<usize>,
    start: Vec<usize>,
}

impl TreeSparsity {
    /// The tree of `parent`; [`CholeskyError::BadParent`] if a parent does not precede its child.
    pub fn new(parent: &[Option<usize>]) -> Result<Self, CholeskyError> {
        let mut tree = TreeSparsity { ancestors: Vec::new(), start: vec![0] };
        for (k, p) in parent.iter().enumerate() {
            if let Some(p) = *p {
                if p >= k {
                    return Err(CholeskyError::BadParent { index: k, parent: p });
                }
                // The ancestors of k are p followed by the ancestors of p.
                tree.ancestors.push(p);
                let (from, to) = (tree.start[p], tree.start[p + 1]);
                tree.ancestors.extend_from_within(from..to);
            }
            tree.start.push(tree.ancestors.len());
        }
        Ok(tree)
    }

    /// The number of indices n.
    pub fn len(&self) -> usize {
        self.start.len() - 1
    }

    /// Whether the tree has no indices.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The ancestors of `k`, nearest first (empty for a root).
    #[inline]
    pub fn ancestors(&self, k: usize) -> &[usize] {
        &self.ancestors[self.start[k]..self.start[k + 1]]
    }
}
