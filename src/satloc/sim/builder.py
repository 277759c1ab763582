"""Builds a simulated world from its description: network, route, poses, scenery, scene."""
import math

import numpy as np

from satloc.geo import LocalCartesian
from satloc.sim import native, network, route, scenery
from satloc.sim.config import WorldError


def to_map(geo_origin, lat, lon):
    x, y, _ = LocalCartesian(geo_origin['lat'], geo_origin['lon']).forward(lat, lon, 0.0)
    return np.asarray(x, float), np.asarray(y, float)


def compass_to_map(bearing_deg):
    """A compass bearing (degrees clockwise from north) as a map angle (radians
    counter-clockwise from east)."""
    return math.radians(90.0 - float(bearing_deg)) % (2 * math.pi)


def map_to_compass(angle_rad):
    """compass_to_map()'s inverse, in [0, 360) degrees."""
    return (90.0 - math.degrees(angle_rad)) % 360.0


def rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


# Optical frame (z forward, x right, y down) expressed in base_link (x forward, y left, z up).
BASE_R_OPTICAL = np.array([[0, 0, 1.0], [-1.0, 0, 0], [0, -1.0, 0]])


def mounts(camera):
    """base_link -> left and right optical frames (4 x 4)."""
    R = rot_y(math.radians(camera['pitch_deg'])) @ BASE_R_OPTICAL
    left, right = np.eye(4), np.eye(4)
    left[:3, :3] = right[:3, :3] = R
    left[:3, 3] = [0.0, 0.0, camera['height_m']]
    right[:3, 3] = left[:3, 3] + R @ np.array([camera['baseline_m'], 0.0, 0.0])
    return left, right


class World:
    """Everything the renderer and the writers need, derived from the world dict."""

    def __init__(self, world):
        self.world = world
        self.rng = np.random.default_rng(world['seed'])
        self.native = native.load()
        roads = world['roads']
        self.geo_origin = dict(roads['geo_origin'])
        if roads['source'] == 'procedural':
            self.net = network.procedural_network(world, self.rng)
        elif roads['source'] == 'osm':
            self.net, self.geo_origin = network.osm_network(world, self.rng, to_map)
        elif roads['source'] == 'geojson':
            self.net, self.geo_origin = network.geojson_network(world, self.rng, to_map)
        else:
            self.net = network.trajectory_network(world, self.rng)
        if not self.net.edges:
            raise WorldError('%s: the road network is empty' % world['_source'])
        terrain = world['terrain']
        self.hills = (float(terrain['hill_amplitude_m']), float(terrain['hill_wavelength_m']))
        self.road_scene = self.native.Scene(self.net.render_roads(), self.hills[0], self.hills[1],
                                            np.zeros((0, 14)), int(world['seed']))
        self._drive()
        self._scenery()

    def height(self, x, y):
        z, _, _ = self.road_scene.terrain(np.c_[np.ravel(x), np.ravel(y)])
        return z

    def _drive(self):
        w, rng = self.world, self.rng
        plan = route.plan_drive(self.net, w, rng)
        s, ego, heading = plan['s'], plan['ego'], plan['heading']
        times, s_k = route.sample_times(s, plan['speed'], float(w['route']['rate_hz']), float(rng.uniform(2, 5)),
                                        plan['stop_index'])
        self.walk, self.centre, self.lane_w = plan['walk'], plan['centre'], plan['lane_w']
        self.path_curvature, self.revisits = plan['curvature'], plan['revisits']
        self.path_s = np.arange(len(self.centre)) * 0.5
        self.times = times
        # s_k: where the car is along the centre line (the traffic drives along it).
        self.s_k = np.interp(s_k, plan['ego_at_centre'], self.path_s)
        x = np.interp(s_k, s, ego[:, 0])
        y = np.interp(s_k, s, ego[:, 1])
        yaw = np.interp(s_k, s, heading)
        z = self.height(x, y)
        _, gx, gy = self.road_scene.terrain(np.c_[x, y])
        fwd = gx * np.cos(yaw) + gy * np.sin(yaw)
        left = -gx * np.sin(yaw) + gy * np.cos(yaw)
        speed = np.gradient(s_k, times) if len(times) > 1 else np.zeros(1)
        accel = np.gradient(speed, times) if len(times) > 1 else np.zeros(1)
        veh = w['vehicle']
        pitch = -np.arctan(fwd) - 0.008 * accel + np.radians(route.smooth_noise(rng, len(x), veh['pitch_noise_deg'], 0.8))
        roll = np.arctan(left) + np.radians(route.smooth_noise(rng, len(x), veh['roll_noise_deg'], 0.8))
        self.poses = []
        for i in range(len(x)):
            T = np.eye(4)
            T[:3, :3] = rot_z(yaw[i]) @ rot_y(pitch[i]) @ rot_x(roll[i])
            T[:3, 3] = [x[i], y[i], z[i]]
            self.poses.append(T)
        self.speed = speed
        self.yaw_rate = np.gradient(np.unwrap(yaw), times) if len(times) > 1 else np.zeros(1)
        if len(self.poses) < 2:
            raise WorldError('%s: the route gives fewer than 2 frames' % w['_source'])

    def _scenery(self):
        w = self.world
        xy = np.array([T[:2, 3] for T in self.poses])
        margin = float(w['satellite']['margin_m'])
        res = float(w['satellite']['resolution_m'])
        lo = np.floor((xy.min(0) - margin) / res) * res
        hi = np.ceil((xy.max(0) + margin) / res) * res
        self.sat_origin = (float(lo[0]), float(lo[1]))
        self.sat_size = (int(round((hi[0] - lo[0]) / res)), int(round((hi[1] - lo[1]) / res)))
        area = (lo[0] - 100.0, lo[1] - 100.0, hi[0] + 100.0, hi[1] + 100.0)
        rows, self.parked = scenery.place_statics(self.net, w, self.rng, self.road_scene, self.height, area)
        self.statics = np.array(rows, float).reshape(-1, 14)
        # Drawn even when the world gives the azimuth, so that the rest of the world (traffic)
        # is the same whatever the sun.
        drawn_az = float(self.rng.uniform(0, 2 * math.pi))
        light = w['lighting']
        self.sun_azimuth = (drawn_az if light['sun_azimuth_deg'] is None
                            else compass_to_map(light['sun_azimuth_deg']))
        self.scene = self.native.Scene(self.net.render_roads(), self.hills[0], self.hills[1], self.statics,
                                       int(w['seed']), self.sun_azimuth, math.radians(light['sun_elevation_deg']),
                                       float(light['ambient']), bool(light['shadows']))
        if w['orthophoto']:
            self._drape(w['orthophoto'])
        self.traffic = scenery.Traffic(self.centre, self.lane_w, self.s_k, self.times, w, self.rng)
        self.mount_left, self.mount_right = mounts(w['camera'])

    def _drape(self, path):
        """The orthophoto, warped onto this world's map grid, as the ground albedo."""
        from satloc.geotiff import import_geotiff
        from satloc.mapbundle import BundleError
        geo = (self.geo_origin['lat'], self.geo_origin['lon'], 0.0)
        try:
            ortho = import_geotiff(path, float(self.world['orthophoto_resolution_m']), geo_origin=geo)
        except BundleError as e:
            raise WorldError('orthophoto: %s' % e)
        # Many orthophotos (16-bit or 11-bit sensors) are dark once in 8 bits: scale each
        # band so that its median is a mid grey (about 0.35 in sRGB), as a viewer's
        # auto-levels does, and keep its 1st percentile black.
        rgb = ortho.rgb.astype(np.float32)
        valid = ortho.valid if np.any(ortho.valid) else np.ones(rgb.shape[:2], bool)
        for c in range(3):
            lo, mid = np.percentile(rgb[:, :, c][valid], [1, 50])
            rgb[:, :, c] = np.clip((rgb[:, :, c] - lo) * (0.35 / max(mid - lo, 1.0)), 0, 1)
        # The photo already holds the sunlight: divide by the renderer's flat-ground
        # irradiance (sky + sun 0.78 sin elevation) to get back an albedo.
        light = self.world['lighting']
        linear = rgb ** 2.2 / (light['ambient'] + 0.78 * math.sin(math.radians(light['sun_elevation_deg'])))
        self.scene.set_albedo_map(linear, ortho.valid.astype(np.uint8), float(ortho.origin[0]),
                                  float(ortho.origin[1]), float(ortho.resolution))

    def camera_poses(self, k):
        T = self.poses[k]
        return T @ self.mount_left, T @ self.mount_right

    def dynamic_rows(self, k):
        return np.array(self.traffic.rows_at(k, self.height), float).reshape(-1, 14)
