// Depth-only drawing of static geometry whose chunks hold no cut-out material (vbct/passes/shadow_draw.py): no
// fragment work at all, so llvmpipe tests and writes depth before shading; shadow.frag, which may discard, has
// it test early but write late, after running per fragment (Sponza: a cascade tile's static redraw ~2x dearer).
void main() {}
