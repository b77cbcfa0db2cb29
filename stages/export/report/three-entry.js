// The parts of three.js the report's 3D view uses, bundled as one IIFE that sets window.THREE.
export {
  Scene, PerspectiveCamera, WebGLRenderer, Color, Group, Mesh, LineSegments, Line, Points,
  BufferGeometry, BufferAttribute, Float32BufferAttribute, MeshLambertMaterial, MeshBasicMaterial,
  LineBasicMaterial, PointsMaterial, AmbientLight, DirectionalLight, HemisphereLight,
  SphereGeometry, ConeGeometry, CylinderGeometry, Vector2, Vector3, Box3, Raycaster, DoubleSide,
  InstancedMesh, Matrix4, Object3D, Quaternion, Sprite, SpriteMaterial, CanvasTexture,
} from 'three';
export { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';
