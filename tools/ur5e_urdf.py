"""Write urdf/ur5e.urdf from UR's published UR5e numbers (its header says where each is from).

python tools/ur5e_urdf.py
"""

import math
from pathlib import Path

A = [0, -0.425, -0.3922, 0, 0, 0]  # m, DH a_i
D = [0.1625, 0, 0, 0.1333, 0.0997, 0.0996]  # m, DH d_i
ALPHA = [math.pi / 2, 0, 0, math.pi / 2, -math.pi / 2, 0]
MASS = [3.761, 8.058, 2.846, 1.37, 1.3, 0.365]  # kg
COM = [
    [0, -0.02561, 0.00193],
    [0.2125, 0, 0.11336],
    [0.15, 0, 0.0265],  # m, in DH frame i
    [0, -0.0018, 0.01634],
    [0, 0.0018, 0.01634],
    [0, 0, -0.001159],
]
TENSOR = [  # ixx, ixy, ixz, iyy, iyz, izz (kg*m^2) at the centre of mass, DH frame i's axes
    (0.00700210, 0.00000073, -0.00001053, 0.00648091, 0.00049994, 0.00657286),
    (0.01505885, -0.00005400, 0.00000563, 0.33388086, -0.00000181, 0.33247207),
    (0.00399632, -0.00001365, 0.00137272, 0.07879254, -0.00000660, 0.07848510),
    (0.00165491, -0.00000282, -0.00000438, 0.00135962, 0.00010157, 0.00126279),
    (0.00135617, -0.00000274, 0.00000444, 0.00127827, -0.00005048, 0.00096614),
    (0.00018694, 0.00000006, -0.00000017, 0.00018908, -0.00000092, 0.00025756),
]
JOINTS = [
    'shoulder_pan_joint',
    'shoulder_lift_joint',
    'elbow_joint',
    'wrist_1_joint',
    'wrist_2_joint',
    'wrist_3_joint',
]
LINKS = [
    'base_link',
    'shoulder_link',
    'upper_arm_link',
    'forearm_link',
    'wrist_1_link',
    'wrist_2_link',
    'wrist_3_link',
]
EFFORT = [150, 150, 150, 28, 28, 28]  # N*m
HEADER = Path(__file__).with_name('ur5e_urdf_header.txt')


def number(x):
    s = f'{x:.9f}'.rstrip('0').rstrip('.')
    return '0' if s in ('-0', '') else s


def triple(values):
    return ' '.join(map(number, values))


def urdf():
    out = [
        '<?xml version="1.0"?>',
        HEADER.read_text().rstrip(),
        '<robot name="ur5e">',
        '  <link name="base_link"/>',
    ]
    for i in range(6):
        origin = (
            ((0, 0, 0), (0, 0, 0)) if i == 0 else ((A[i - 1], 0, D[i - 1]), (ALPHA[i - 1], 0, 0))
        )
        out += [
            f'  <joint name="{JOINTS[i]}" type="revolute">',
            f'    <parent link="{LINKS[i]}"/>',
            f'    <child link="{LINKS[i + 1]}"/>',
            f'    <origin xyz="{triple(origin[0])}" rpy="{triple(origin[1])}"/>',
            '    <axis xyz="0 0 1"/>',
            f'    <limit lower="-6.283185307" upper="6.283185307" effort="{EFFORT[i]}" '
            'velocity="3.14159265"/>',
            '  </joint>',
        ]
        # link i's URDF frame is DH frame i-1 turned by q_i: its centre of mass is at
        # Tz(d) Tx(a) Rx(alpha) c
        x, y, z = COM[i]
        ca, sa = math.cos(ALPHA[i]), math.sin(ALPHA[i])
        p = (A[i] + x, y * ca - z * sa, D[i] + y * sa + z * ca)
        ixx, ixy, ixz, iyy, iyz, izz = TENSOR[i]
        out += [
            f'  <link name="{LINKS[i + 1]}">',
            '    <inertial>',
            f'      <origin xyz="{triple(p)}" rpy="{number(ALPHA[i])} 0 0"/>',
            f'      <mass value="{MASS[i]}"/>',
            f'      <inertia ixx="{ixx}" ixy="{ixy}" ixz="{ixz}" '
            f'iyy="{iyy}" iyz="{iyz}" izz="{izz}"/>',
            '    </inertial>',
            '  </link>',
        ]
    out += [
        '  <joint name="flange" type="fixed">',
        '    <parent link="wrist_3_link"/>',
        '    <child link="tool0"/>',
        f'    <origin xyz="0 0 {D[5]}" rpy="0 0 0"/>',
        '  </joint>',
        '  <link name="tool0"/>',
        '</robot>',
        '',
    ]
    return '\n'.join(out)


if __name__ == '__main__':
    target = Path(__file__).resolve().parent.parent / 'urdf' / 'ur5e.urdf'
    target.write_text(urdf())
    print(f'wrote {target}')
