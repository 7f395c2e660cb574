from glob import glob

from setuptools import find_packages, setup

package_name = 'fjedr_ros'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    # the compiled arm period's source, built on first use (fjedr_ros/core/native)
    package_data={'fjedr_ros.core.native': ['arm_period.cpp']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/params', sorted(glob('params/*.yaml') + glob('params/*.xml') + glob('params/*.json'))),
        ('share/' + package_name + '/urdf', sorted(glob('urdf/*.urdf'))),
        ('share/' + package_name + '/msg', sorted(glob('msg_defs/msg/*.msg'))),
        # the nodes, where `ros2 run fjedr_ros <node>` looks (scripts/ says why they are shell)
        ('lib/' + package_name, sorted(glob('scripts/*'))),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='fjedr_ros maintainers',
    maintainer_email='maintainers@users.noreply.fjedrros.example',
    description='Voltage-based adaptive control (DAFC, FAT) of flexible-joint electrically driven robots',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'fjedr-sim = fjedr_ros.cli.sim:main',
            'fjedr-experiment = fjedr_ros.cli.experiment:main',
            'fjedr-report = fjedr_ros.cli.report:main',
            'fjedr-bounds = fjedr_ros.cli.bounds:main',
            'fjedr-bag-recover = fjedr_ros.cli.bag_recover:main',
            'fjedr-sweep = fjedr_ros.cli.sweep:main',
            'fjedr-rig-emulator = fjedr_ros.cli.rig_emulator:main',
            'fjedr-rig-firmware = fjedr_ros.cli.rig_firmware:main',
            'fjedr-calibrate = fjedr_ros.cli.calibrate:main',
            'fjedr-tune = fjedr_ros.cli.tune:main',
            'fjedr-firewall = fjedr_ros.cli.firewall:main',
        ],
        # controllers are plug-ins (fjedr_ros/core/controllers/plugin.py); ours register as any
        'fjedr_ros.controllers': [
            'dafc = fjedr_ros.core.controllers.dafc:PLUGIN',
            'fat = fjedr_ros.core.controllers.fat:PLUGIN',
            'pd = fjedr_ros.core.controllers.baselines:PD_PLUGIN',
            'pid = fjedr_ros.core.controllers.baselines:PID_PLUGIN',
        ],
    },
)
