// urdf-loader imports three.js's STL and COLLADA loaders for its default mesh loading. The 3D
// scene never uses them: Baxter's meshes are .glb, loaded by GLTFLoader in scene3d.js. The
// page's import map points both imports here, so they are not vendored.
class NotVendored {
  constructor() {
    throw new Error("this loader is not vendored: the 3D scene loads .glb meshes only");
  }
}
export class STLLoader extends NotVendored {}
export class ColladaLoader extends NotVendored {}
