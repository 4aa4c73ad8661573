r"""
The interface packages of interfaces/ are the released Jazzy definitions.

- Every .msg/.srv/.action file is byte-for-byte the released file: its git blob id
  (sha1 of "blob <size>\0" + content) is the one in the release's tree
  (simulation_interfaces 1.5.1, geometry2 0.36.4).
- The RIHS01 type hashes that rosidl generated for the workspace build (share/<pkg>/*/
  *.json) are the ones listed here; tf2_msgs/msg/TFMessage's is also the hash that a
  ROS 2 Jazzy robot_state_publisher reports for /tf. Skipped for a package that comes
  from another prefix (e.g. /opt/ros/jazzy), whose build is not ours.
"""

import hashlib
import json
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
INTERFACES = ROOT / 'interfaces'

RELEASED_BLOBS = {
    'simulation_interfaces/action/SimulateSteps.action':
        '4ba9ab72acb0e52e09b04326e88f3d77aeebb808',
    'simulation_interfaces/msg/EntityState.msg': 'c1a128dd617fdde50db2ed023df24c57b86fc4a0',
    'simulation_interfaces/msg/Result.msg': '64f3879daecb0eaeeab3b363b8e8bb6c3cb987e3',
    'simulation_interfaces/msg/SimulationState.msg': '24246f7aae53829e307652f4ce1fccb0c0ae8c42',
    'simulation_interfaces/msg/SimulatorFeatures.msg': '1073dee5931dd85e353939187f80bcdb527886f2',
    'simulation_interfaces/srv/GetEntityState.srv': 'b054ec26440a62775d242d6f8521f491c5563293',
    'simulation_interfaces/srv/GetSimulationState.srv': '9b4cd2cdbc52ac4bbd2e372ed838fa923b041830',
    'simulation_interfaces/srv/GetSimulatorFeatures.srv':
        '785efa84e2762a9c612e17108b9b201743fa09c3',
    'simulation_interfaces/srv/ResetSimulation.srv': 'a53afd53dc65c42566227e7d7f7ce3cce61c10d7',
    'simulation_interfaces/srv/SetEntityState.srv': '2e42e8b444090d29e7dd679340e0fdea0f1057bf',
    'simulation_interfaces/srv/SetSimulationState.srv': 'e5a96044049b675d4e77972008883b95b98d7ba6',
    'simulation_interfaces/srv/StepSimulation.srv': '6ec13766930f8accaee68db20391931379753d0f',
    'tf2_msgs/msg/TFMessage.msg': 'fda1e4d0985406667d26b7b36cbbedc9bb497074',
}

TYPE_HASHES = {
    'tf2_msgs/msg/TFMessage':
        'RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087',
    'simulation_interfaces/action/SimulateSteps':
        'RIHS01_f0837c898e1219cd73bf4c041feab41e8c533e8e1057e982744dba7b093467eb',
    'simulation_interfaces/msg/EntityState':
        'RIHS01_2e0464a85eb80a939025075d6c20761eca6a4cb9d6baf2c0ba373467c8b598d0',
    'simulation_interfaces/msg/Result':
        'RIHS01_cf43a306adff3337a0a47143d8f5689933bc70a30478f13b077dc1fe3bc5ad17',
    'simulation_interfaces/msg/SimulationState':
        'RIHS01_bb9f87ccdd98fba113052a512d9801e84ce732d0a2b3c2b0cb281828de36e415',
    'simulation_interfaces/msg/SimulatorFeatures':
        'RIHS01_8b101c8529bc0ea3dcf056078254768f39832b9ef0adaf93bd5cea96c0de3305',
    'simulation_interfaces/srv/GetEntityState':
        'RIHS01_749c91f2a2353d98367b64f2995a0f5842ce92a08ec1ffb3e185540a91557fb5',
    'simulation_interfaces/srv/GetSimulationState':
        'RIHS01_3362dcebee4b1afebbf9c4beee5c79c1455385aded62092a892d61fde8644f30',
    'simulation_interfaces/srv/GetSimulatorFeatures':
        'RIHS01_abb9439c8cf196722a469fb6c68b44b484f198c2a1356ac38849a29c2a20a794',
    'simulation_interfaces/srv/ResetSimulation':
        'RIHS01_4ce285d7ff9b8ac70dcc95161f32bf54c05a6f4b13427990e41ab40c36c39646',
    'simulation_interfaces/srv/SetEntityState':
        'RIHS01_ca210e7d2b66629ae133c8e1edf5246e618106d75c78ed0556c0e7a33c59ee5e',
    'simulation_interfaces/srv/SetSimulationState':
        'RIHS01_a868b916dce49974f637ba252141258c4b07b0c06858b88af560e3eb6bfbcb30',
    'simulation_interfaces/srv/StepSimulation':
        'RIHS01_913fe0653690ce6bf8f09f316e6a626747012e9fca31e26719910d417aa8565c',
}


def git_blob_id(path):
    data = path.read_bytes()
    return hashlib.sha1(b'blob %d\0' % len(data) + data).hexdigest()


def test_definitions_are_the_released_files():
    found = {str(p.relative_to(INTERFACES)) for p in INTERFACES.glob('*/*/*')
             if p.suffix in ('.msg', '.srv', '.action')}
    assert found == set(RELEASED_BLOBS)
    for name, blob in RELEASED_BLOBS.items():
        assert git_blob_id(INTERFACES / name) == blob, f'{name} differs from the release'


@pytest.mark.parametrize('type_name', sorted(TYPE_HASHES))
def test_generated_type_hashes(type_name):
    from ament_index_python.packages import get_package_share_directory
    package, kind, name = type_name.split('/')
    share = pathlib.Path(get_package_share_directory(package))
    if not share.resolve().is_relative_to((ROOT / 'install').resolve()):
        pytest.skip(f'{package} comes from {share}, not from this workspace')
    description = json.loads((share / kind / f'{name}.json').read_text())
    hashes = {h['type_name']: h['hash_string'] for h in description['type_hashes']}
    assert hashes[type_name] == TYPE_HASHES[type_name]
