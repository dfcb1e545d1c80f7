//! A model's class ids onto our vehicle classes: COCO's two numberings, what
//! `export-training` writes, or a list given on the command line.

use urbanflow::types::VehicleClass;

/// A model's class ids onto vehicle classes (ids that map to nothing are dropped).
#[derive(Debug, Clone, PartialEq)]
pub struct ClassMap(pub Vec<(i64, VehicleClass)>);

impl ClassMap {
    /// COCO's 80 contiguous classes (Ultralytics, mmdetection): 2 car, 3 motorcycle,
    /// 5 bus, 7 truck.
    pub fn coco80() -> Self {
        ClassMap(vec![
            (2, VehicleClass::Car),
            (3, VehicleClass::Motorcycle),
            (5, VehicleClass::Bus),
            (7, VehicleClass::Truck),
        ])
    }
    /// COCO category ids (torchvision): 3 car, 4 motorcycle, 6 bus, 8 truck.
    pub fn coco91() -> Self {
        ClassMap(vec![
            (3, VehicleClass::Car),
            (4, VehicleClass::Motorcycle),
            (6, VehicleClass::Bus),
            (8, VehicleClass::Truck),
        ])
    }
    /// What `export-training` writes: 0 car, 1 van, 2 truck, 3 bus.
    pub fn urbanflow() -> Self {
        ClassMap(
            crate::detect::export::TRAINING_CLASSES
                .iter()
                .enumerate()
                .map(|(i, c)| (i as i64, *c))
                .collect(),
        )
    }
    /// `coco80`, `coco91`, `urbanflow`, or explicit pairs `2=car,7=truck`.
    pub fn parse(s: &str) -> Result<Self, String> {
        match s {
            "coco80" => return Ok(Self::coco80()),
            "coco91" => return Ok(Self::coco91()),
            "urbanflow" => return Ok(Self::urbanflow()),
            _ => {}
        }
        let mut out = Vec::new();
        for part in s.split(',').filter(|p| !p.trim().is_empty()) {
            let (id, class) = part
                .split_once('=')
                .ok_or_else(|| format!("class map entry {part:?} is not ID=CLASS (e.g. 2=car)"))?;
            let id: i64 = id
                .trim()
                .parse()
                .map_err(|_| format!("class id {id:?} is not an integer"))?;
            let class: VehicleClass = class.trim().parse().map_err(|e| format!("{e}"))?;
            out.push((id, class));
        }
        if out.is_empty() {
            return Err(format!(
                "class map {s:?} is empty (use coco80, coco91, urbanflow or ID=CLASS,...)"
            ));
        }
        Ok(ClassMap(out))
    }
    pub fn get(&self, id: i64) -> Option<VehicleClass> {
        self.0.iter().find(|(i, _)| *i == id).map(|(_, c)| *c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn class_maps_parse() {
        assert_eq!(
            ClassMap::parse("coco80").unwrap().get(7),
            Some(VehicleClass::Truck)
        );
        let m = ClassMap::parse("0=car, 4=bus").unwrap();
        assert_eq!(m.get(4), Some(VehicleClass::Bus));
        assert_eq!(m.get(1), None);
        assert!(ClassMap::parse("0=tractor").is_err());
        assert!(ClassMap::parse("car").is_err());
    }
}
