// Writes a tree from ez-tree (a three.js procedural tree generator, npm @dgreenheck/ez-tree) as
// an OBJ with its MTL and textures, for windcap's bind tests: a plant windcap did not model.
//
//   node tools/plants/ez_tree.mjs PRESET SEED OUT_DIR
//
// PRESET is one of ez-tree's presets ('Oak Medium', 'Bush 1', 'Ash Small', 'Pine Medium', ...). The
// branches are one object (a tube per branch, each its own piece), the leaves another (a quad
// per leaf, two crossed where the preset says so).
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
if (!(preset in TreePreset)) {
  console.error(`ez_tree.mjs: no preset '${preset}'; ez-tree has: ${Object.keys(TreePreset).join(', ')}`);
  process.exit(2);
}
tree.loadPreset(preset);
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
console.log(`ez-tree ${preset}: ${base} points -> ${path.join(out, 'tree.obj')}`);
