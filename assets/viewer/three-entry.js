// Input of the bundle three-bundle.min.js (built by scripts/vendor_viewer.sh with esbuild).
// Only the names viewer.js uses are exported, so esbuild drops the rest of three.js.
export {
  WebGLRenderer, Scene, PerspectiveCamera, Color, HemisphereLight, DirectionalLight,
  Box3, Box3Helper, Vector2, Vector3, Raycaster, Mesh, PlaneGeometry, ShadowMaterial,
  GridHelper, PCFShadowMap, NeutralToneMapping, SRGBColorSpace, REVISION,
} from "three";
export { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";
export { OrbitControls } from "three/addons/controls/OrbitControls.js";
