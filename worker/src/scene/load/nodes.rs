//! Section 2 of docs/scene-conventions.md: the nodes a scene reaches must
//! form trees (glTF 2.0, 3.5.3: "the node hierarchy MUST be a set of
//! disjoint strict trees"), checked before anything walks them: a node
//! that was its own child overflowed the worker's stack, and 48 nodes each
//! with the children [i + 1, i + 1] were walked 2^48 times.

/// Nesting deeper than this is refused: the walk is recursive, on threads
/// with stacks of 2 MB (real files nest some tens of levels).
pub const MAX_DEPTH: usize = 256;

/// `Err((node, why))` unless the nodes reachable from `scene` form trees:
/// no node is a child twice (of one node or of two), no root of the scene
/// is anyone's child or listed twice, and no tree is deeper than
/// [`MAX_DEPTH`]. Then every reachable node is reached once.
pub fn check_trees(doc: &gltf::Document, scene: &gltf::Scene) -> Result<(), (usize, String)> {
    let mut parent: Vec<Option<usize>> = vec![None; doc.nodes().len()];
    for node in doc.nodes() {
        for child in node.children() {
            if let Some(p) = parent[child.index()].replace(node.index()) {
                return Err((
                    child.index(),
                    format!(
                        "it is a child of node {p} and of node {}: glTF nodes form trees",
                        node.index()
                    ),
                ));
            }
        }
    }
    let mut seen = vec![false; parent.len()];
    let mut stack: Vec<(gltf::Node, usize)> = Vec::new();
    for root in scene.nodes() {
        if let Some(p) = parent[root.index()] {
            return Err((
                root.index(),
                format!(
                    "scene {} lists it as a root, but it is a child of node {p}",
                    scene.index()
                ),
            ));
        }
        if std::mem::replace(&mut seen[root.index()], true) {
            return Err((
                root.index(),
                format!("scene {} lists it twice", scene.index()),
            ));
        }
        stack.push((root, 1));
    }
    // With one parent each and roots without one, nothing reachable is
    // reached twice; the depth is all that is left to check.
    while let Some((node, depth)) = stack.pop() {
        if depth > MAX_DEPTH {
            return Err((
                node.index(),
                format!("it is nested {depth} deep, more than {MAX_DEPTH}"),
            ));
        }
        stack.extend(node.children().map(|c| (c, depth + 1)));
    }
    Ok(())
}
