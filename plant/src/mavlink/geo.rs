//! Geodesy as PX4's `lib/geo` (`MapProjection`): latitude, longitude and altitude to the scenario's local
//! NED frame and back, by the azimuthal equidistant projection on a sphere of radius
//! [`EARTH_RADIUS_M`] around a home point.
//!
//! The projection keeps distances and bearings from home exact on the sphere: a point at great-circle
//! distance `c R` and initial bearing `β` from home maps to `(c R cos β, c R sin β)`. Altitude is AMSL
//! (m, up); the NED `z` is `alt_home − alt`. PX4 returns `x`, `y` as `f32`; here they stay `f64` so a
//! round trip is exact to rounding (the wire quantisation is applied separately, [`super::quantise`]).

use nalgebra::Vector3;

/// PX4's `CONSTANTS_RADIUS_OF_EARTH` (m).
pub const EARTH_RADIUS_M: f64 = 6_371_000.0;

/// The home point: the origin of the local NED frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Home {
    /// Latitude (deg, WGS84, north positive).
    pub lat_deg: f64,
    /// Longitude (deg, east positive).
    pub lon_deg: f64,
    /// Altitude above mean sea level (m).
    pub alt_m: f64,
}

impl Default for Home {
    /// PX4 SITL's default home (Zürich Irchel park, `PX4_HOME_LAT/LON/ALT`).
    fn default() -> Self {
        Self {
            lat_deg: 47.397742,
            lon_deg: 8.545594,
            alt_m: 488.0,
        }
    }
}

/// Why a home point is unusable.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HomeError {
    /// Latitude not finite or outside (−90°, 90°) (the projection is singular at the poles).
    Latitude(f64),
    /// Longitude not finite or outside [−180°, 180°].
    Longitude(f64),
    /// Altitude not finite.
    Altitude(f64),
}

impl std::fmt::Display for HomeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Latitude(v) => write!(
                f,
                "home latitude = {v} deg: must be finite and strictly inside (-90, 90)"
            ),
            Self::Longitude(v) => write!(f, "home longitude = {v} deg: must be finite and in [-180, 180]"),
            Self::Altitude(v) => write!(f, "home altitude = {v} m: must be finite"),
        }
    }
}

impl std::error::Error for HomeError {}

/// A geodetic position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geodetic {
    pub lat_deg: f64,
    pub lon_deg: f64,
    /// AMSL (m, up).
    pub alt_m: f64,
}

/// PX4's `MapProjection` around a home, with altitude.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalProjection {
    home: Home,
    lat0_rad: f64,
    lon0_rad: f64,
    sin_lat0: f64,
    cos_lat0: f64,
}

impl LocalProjection {
    /// The projection around `home` (PX4 `initReference`).
    pub fn new(home: Home) -> Result<Self, HomeError> {
        if !(home.lat_deg.is_finite() && home.lat_deg > -90.0 && home.lat_deg < 90.0) {
            return Err(HomeError::Latitude(home.lat_deg));
        }
        if !(home.lon_deg.is_finite() && (-180.0..=180.0).contains(&home.lon_deg)) {
            return Err(HomeError::Longitude(home.lon_deg));
        }
        if !home.alt_m.is_finite() {
            return Err(HomeError::Altitude(home.alt_m));
        }
        let lat0_rad = home.lat_deg.to_radians();
        Ok(Self {
            home,
            lat0_rad,
            lon0_rad: home.lon_deg.to_radians(),
            sin_lat0: lat0_rad.sin(),
            cos_lat0: lat0_rad.cos(),
        })
    }

    /// The home point.
    pub fn home(&self) -> Home {
        self.home
    }

    /// Geodetic position to local NED (m): PX4 `project` for north/east, `alt_home − alt` for down.
    pub fn to_ned(&self, g: &Geodetic) -> Vector3<f64> {
        let lat = g.lat_deg.to_radians();
        let (sin_lat, cos_lat) = lat.sin_cos();
        let d_lon = g.lon_deg.to_radians() - self.lon0_rad;
        let (sin_d_lon, cos_d_lon) = d_lon.sin_cos();
        let arg = (self.sin_lat0 * sin_lat + self.cos_lat0 * cos_lat * cos_d_lon).clamp(-1.0, 1.0);
        let c = arg.acos();
        let k = if c.abs() > 0.0 { c / c.sin() } else { 1.0 };
        let north = k * (self.cos_lat0 * sin_lat - self.sin_lat0 * cos_lat * cos_d_lon) * EARTH_RADIUS_M;
        let east = k * cos_lat * sin_d_lon * EARTH_RADIUS_M;
        Vector3::new(north, east, self.home.alt_m - g.alt_m)
    }

    /// Local NED (m) to geodetic: PX4 `reproject`, altitude `alt_home − down`.
    pub fn to_geodetic(&self, p_ned: &Vector3<f64>) -> Geodetic {
        let x = p_ned.x / EARTH_RADIUS_M;
        let y = p_ned.y / EARTH_RADIUS_M;
        let c = (x * x + y * y).sqrt();
        let alt_m = self.home.alt_m - p_ned.z;
        if c.abs() > 0.0 {
            let (sin_c, cos_c) = c.sin_cos();
            let arg = (cos_c * self.sin_lat0 + x * sin_c * self.cos_lat0 / c).clamp(-1.0, 1.0);
            let lat = arg.asin();
            let lon = self.lon0_rad + (y * sin_c).atan2(c * self.cos_lat0 * cos_c - x * self.sin_lat0 * sin_c);
            Geodetic {
                lat_deg: lat.to_degrees(),
                lon_deg: lon.to_degrees(),
                alt_m,
            }
        } else {
            Geodetic {
                lat_deg: self.home.lat_deg,
                lon_deg: self.home.lon_deg,
                alt_m,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn proj(lat: f64, lon: f64) -> LocalProjection {
        LocalProjection::new(Home {
            lat_deg: lat,
            lon_deg: lon,
            alt_m: 0.0,
        })
        .unwrap()
    }

    /// Great-circle distance (haversine) and initial bearing on the same sphere: an independent
    /// computation of what the azimuthal equidistant projection must preserve.
    fn haversine_bearing(lat1: f64, lon1: f64, lat2: f64, lon2: f64) -> (f64, f64) {
        let (p1, p2) = (lat1.to_radians(), lat2.to_radians());
        let dl = (lon2 - lon1).to_radians();
        let a = ((p2 - p1) / 2.0).sin().powi(2) + p1.cos() * p2.cos() * (dl / 2.0).sin().powi(2);
        let d = 2.0 * EARTH_RADIUS_M * a.sqrt().atan2((1.0 - a).sqrt());
        let b = (dl.sin() * p2.cos()).atan2(p1.cos() * p2.sin() - p1.sin() * p2.cos() * dl.cos());
        (d, b)
    }

    /// PX4's `MapProjectionAbsolute`: one degree north of (0, 0) is R π/180 = 111 194.93 m north.
    #[test]
    fn one_degree_of_latitude_at_the_equator() {
        let p = proj(0.0, 0.0);
        let n = p.to_ned(&Geodetic {
            lat_deg: 1.0,
            lon_deg: 0.0,
            alt_m: 0.0,
        });
        assert!(
            (n.x - EARTH_RADIUS_M * std::f64::consts::PI / 180.0).abs() < 1e-6,
            "{n}"
        );
        assert!((n.x - 111_194.93).abs() < 0.01 && n.y.abs() < 1e-9 && n.z == 0.0);
        // One degree east on the equator is the same arc.
        let e = p.to_ned(&Geodetic {
            lat_deg: 0.0,
            lon_deg: 1.0,
            alt_m: 0.0,
        });
        assert!((e.y - n.x).abs() < 1e-6 && e.x.abs() < 1e-9);
    }

    /// Distance and bearing from home are those of the sphere (independent haversine formula), for
    /// points from centimetres to 50 km around several homes.
    #[test]
    fn distances_and_bearings_from_home_are_great_circle() {
        for (lat0, lon0) in [(47.3566094, 8.5190237), (-33.0, 18.0), (0.0, 179.9), (70.0, -20.0)] {
            let p = proj(lat0, lon0);
            for (dlat, dlon) in [(1e-7, 0.0), (0.0, 3e-7), (0.01, -0.02), (-0.3, 0.2), (0.2, 0.45)] {
                let (lat, lon) = (lat0 + dlat, lon0 + dlon);
                let ned = p.to_ned(&Geodetic {
                    lat_deg: lat,
                    lon_deg: lon,
                    alt_m: 0.0,
                });
                let (d, b) = haversine_bearing(lat0, lon0, lat, lon);
                let r = ned.x.hypot(ned.y);
                assert!((r - d).abs() < 1e-6 * d.max(1.0), "home {lat0},{lon0}: {r} vs {d}");
                if d > 1.0 {
                    assert!((ned.y.atan2(ned.x) - b).abs() < 1e-9, "bearing at {lat},{lon}");
                }
            }
        }
    }

    /// NED → geodetic → NED returns the point (sub-µm), and geodetic → NED → geodetic returns the
    /// angles to 1e-12 deg (PX4's `reprojectProject` / `projectReproject`, on its own fixture home).
    #[test]
    fn round_trips() {
        let p = LocalProjection::new(Home {
            lat_deg: 47.3566094,
            lon_deg: 8.5190237,
            alt_m: 488.0,
        })
        .unwrap();
        for ned in [
            Vector3::new(0.5, 1.0, 0.0),
            Vector3::new(240.0, 240.0, -20.0),
            Vector3::new(-1234.5, 987.6, 12.0),
            Vector3::new(40_000.0, -30_000.0, -500.0),
        ] {
            let back = p.to_ned(&p.to_geodetic(&ned));
            assert!((back - ned).norm() < 1e-6, "{ned} -> {back}");
        }
        let g = Geodetic {
            lat_deg: 47.35661697387695,
            lon_deg: 8.519050598144531,
            alt_m: 500.0,
        };
        let back = p.to_geodetic(&p.to_ned(&g));
        assert!((back.lat_deg - g.lat_deg).abs() < 1e-12 && (back.lon_deg - g.lon_deg).abs() < 1e-12);
        assert!((back.alt_m - g.alt_m).abs() < 1e-12);
        assert_eq!(p.to_ned(&g).z, -12.0);
        // Home itself.
        let h = p.to_geodetic(&Vector3::zeros());
        assert_eq!((h.lat_deg, h.lon_deg, h.alt_m), (47.3566094, 8.5190237, 488.0));
    }

    /// PX4's `ReprojectDefensiveConstraints`: near the pole the clamped arguments keep it finite.
    #[test]
    fn near_the_pole_stays_finite_and_bad_homes_are_refused() {
        let p = proj(89.9999, 0.0);
        let g = p.to_geodetic(&Vector3::new(10.0, 10.0, 0.0));
        assert!(g.lat_deg.is_finite() && g.lon_deg.is_finite());
        assert!(matches!(proj_err(90.0, 0.0), Err(HomeError::Latitude(_))));
        assert!(matches!(proj_err(f64::NAN, 0.0), Err(HomeError::Latitude(_))));
        assert!(matches!(proj_err(0.0, 181.0), Err(HomeError::Longitude(_))));
        assert!(proj_err(0.0, 181.0).unwrap_err().to_string().contains("181"));
    }

    fn proj_err(lat: f64, lon: f64) -> Result<LocalProjection, HomeError> {
        LocalProjection::new(Home {
            lat_deg: lat,
            lon_deg: lon,
            alt_m: 0.0,
        })
    }
}
