// Writes a tree from ez-tree (a three.js procedural tree generator, npm @dgreenheck/ez-tree) as
// an OBJ with its MTL and textures, for windcap's bind tests: a plant windcap did not model.
//
//   node tools/plants/ez_tree.mjs PRESET SEED OUT_DIR
//
// PRESET is one of ez-tree's presets ('Oak Medium', 'Bush 1', 'Ash Small', 'Pine Medium', ...). The
// branches are one object (a tube per branch, each its own piece), the leaves another (a quad
// per leaf, two crossed where the preset says so). truth.json beside it holds the generator's own
// hierarchy: each branch's points (first, count, in the OBJ's order: `rings` rings of `ring`
// points, the last of each the first again), its parent (-1 for the trunk), and each leaf quad's
// points and the branch carrying it.
import fs from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

// ez-tree loads its textures through three's TextureLoader, which needs a DOM: a stand-in that
// loads nothing (the geometry does not depend on the textures; the OBJ names the files).
globalThis.document = {
  createElementNS: () => ({ addEventListener() {}, removeEventListener() {}, style: {} }),
};

const { Tree, TreePreset } = await import('@dgreenheck/ez-tree');

const [preset, seed, out] = process.argv.slice(2);
if (!preset || !seed || !out) {
  console.error('usage: node tools/plants/ez_tree.mjs PRESET SEED OUT_DIR');
  process.exit(2);
}
const tree = new Tree();
// The generator's own hierarchy, recorded as it grows the tree: each branch's points (a range of
// the branch geometry's), its parent branch, and each leaf's points and the branch carrying it.
const truth = { branches: [], leaves: [] };
const ids = new Map();
const grow = tree.generateBranch;
tree.generateBranch = function (branch) {
  const id = truth.branches.length;
  const first = this.branches.verts.length / 3;
  const queued = this.branchQueue.length;
  const leaves = this.leaves.verts.length / 3;
  truth.branches.push({
    first,
    count: 0,
    parent: ids.has(branch) ? ids.get(branch) : -1,
    rings: branch.sectionCount + 1,
    ring: branch.segmentCount + 1,
  });
  grow.call(this, branch);
  truth.branches[id].count = this.branches.verts.length / 3 - first;
  for (const child of this.branchQueue.slice(queued)) ids.set(child, id);
  for (let v = leaves; v < this.leaves.verts.length / 3; v += 4) truth.leaves.push({ first: v, count: 4, branch: id });
};
if (!(preset in TreePreset)) {
  console.error(`ez_tree.mjs: no preset '${preset}'; ez-tree has: ${Object.keys(TreePreset).join(', ')}`);
  process.exit(2);
}
tree.options.copy(TreePreset[preset]);
tree.options.seed = Number(seed);
tree.generate();

fs.mkdirSync(out, { recursive: true });
const assets = path.join(path.dirname(fileURLToPath(import.meta.resolve('@dgreenheck/ez-tree'))), '..', 'src', 'lib', 'assets');
const bark = tree.options.bark.type;
const leaf = tree.options.leaves.type;
fs.copyFileSync(path.join(assets, 'bark', `${bark}_color_1k.jpg`), path.join(out, 'bark.jpg'));
fs.copyFileSync(path.join(assets, 'leaves', `${leaf}_color.png`), path.join(out, 'leaf.png'));
fs.writeFileSync(
  path.join(out, 'tree.mtl'),
  'newmtl bark\nKd 0.6 0.5 0.4\nmap_Kd bark.jpg\n\nnewmtl leaf\nKd 0.4 0.6 0.3\nmap_Kd leaf.png\nmap_d leaf.png\n',
);

const lines = [`# ez-tree ${preset}, seed ${seed}`, 'mtllib tree.mtl'];
let base = 0;
for (const [name, material, g] of [['branches', 'bark', tree.branches], ['leaves', 'leaf', tree.leaves]]) {
  lines.push(`o ${name}`, `usemtl ${material}`);
  const n = g.verts.length / 3;
  for (let i = 0; i < n; i++) lines.push(`v ${g.verts[3 * i]} ${g.verts[3 * i + 1]} ${g.verts[3 * i + 2]}`);
  for (let i = 0; i < n; i++) lines.push(`vt ${g.uvs[2 * i]} ${g.uvs[2 * i + 1]}`);
  for (let i = 0; i < n; i++) lines.push(`vn ${g.normals[3 * i]} ${g.normals[3 * i + 1]} ${g.normals[3 * i + 2]}`);
  for (let i = 0; i < g.indices.length; i += 3) {
    const f = [0, 1, 2].map((k) => g.indices[i + k] + 1 + base);
    lines.push(`f ${f.map((v) => `${v}/${v}/${v}`).join(' ')}`);
  }
  base += n;
}
fs.writeFileSync(path.join(out, 'tree.obj'), lines.join('\n') + '\n');
// In the OBJ's numbering: the leaves' points follow the branches'.
const branchPoints = tree.branches.verts.length / 3;
for (const l of truth.leaves) l.first += branchPoints;
fs.writeFileSync(path.join(out, 'truth.json'), JSON.stringify(truth));
console.log(`ez-tree ${preset}: ${base} points -> ${path.join(out, 'tree.obj')}`);
