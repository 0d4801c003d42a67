// three.js's own BVHLoader as an independent reader of BVH files (tests/io/test_bvh_threejs.py).
//
//   node three_bvh.mjs REQUEST.json RESULT.json [NODE_MODULES]
//
// REQUEST.json is {"files": [{"path": "...", "times": [t0, t1, ...]}, ...]}. Each file is parsed
// with `new BVHLoader().parse(text)` (no browser, no FileLoader), its clip is played by an
// AnimationMixer on the skeleton's root bone at every requested time, and RESULT.json gets, per
// path, {"names": [...], "duration": s, "positions": [[[x, y, z] per bone] per time]} with the
// bones in BVHLoader's order (depth-first file order, End Sites included and named "ENDSITE"),
// or {"error": message}. NODE_MODULES defaults to .ci/node/node_modules (where .ci/run installs
// three@0.187.0).
//
// How the clip is played: LoopOnce with clampWhenFinished, so that the clip's last key (time ==
// duration) is not wrapped to the first one as LoopRepeat does; the action's time is set directly
// and the mixer updated by 0 s, then the world matrices are updated from the root.

import { readFileSync, writeFileSync } from 'node:fs';
import { dirname, join, resolve } from 'node:path';
import { fileURLToPath, pathToFileURL } from 'node:url';

const [request, result, given] = process.argv.slice(2);
if (!request || !result) {
	console.error('usage: node three_bvh.mjs REQUEST.json RESULT.json [NODE_MODULES]');
	process.exit(2);
}
const here = dirname(fileURLToPath(import.meta.url));
const modules = resolve(given ?? join(here, '..', '..', '.ci', 'node', 'node_modules'));
// the same file BVHLoader's own `import ... from 'three'` resolves to (package "exports" ".")
const THREE = await import(pathToFileURL(join(modules, 'three', 'build', 'three.module.js')).href);
const { BVHLoader } = await import(
	pathToFileURL(join(modules, 'three', 'examples', 'jsm', 'loaders', 'BVHLoader.js')).href
);

function play(text, times) {
	const { skeleton, clip } = new BVHLoader().parse(text);
	const root = skeleton.bones[0];
	const mixer = new THREE.AnimationMixer(root);
	const action = mixer.clipAction(clip);
	action.setLoop(THREE.LoopOnce, 1);
	action.clampWhenFinished = true;
	action.play();
	const world = new THREE.Vector3();
	const positions = [];
	for (const t of times) {
		action.enabled = true;
		action.paused = false;
		action.time = t;
		mixer.update(0);
		root.updateMatrixWorld(true);
		positions.push(skeleton.bones.map((b) => b.getWorldPosition(world).toArray()));
	}
	return { names: skeleton.bones.map((b) => b.name), duration: clip.duration, positions };
}

const out = {};
for (const { path, times } of JSON.parse(readFileSync(request, 'utf8')).files) {
	try {
		out[path] = play(readFileSync(path, 'utf8'), times);
	} catch (e) {
		out[path] = { error: `${path}: ${e && e.stack ? e.stack : e}` };
	}
}
writeFileSync(result, JSON.stringify(out));
