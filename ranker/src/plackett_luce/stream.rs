//! Reading the `{items, rankings, weights}` input straight into the compact [`Rankings`]
//! (flat `u32` members), without a tree of strings in between: the 1,000-item / 200,000-ranking
//! input is 10 MB of JSON, and holding it as `Vec<Vec<Vec<String>>>` cost ~290 MB.
//!
//! Names are looked up as they are read. The object's keys may come in any order: when
//! `rankings` comes before `items`, its names are interned first and resolved at the end.
//! Every problem is the same typed [`PlError`] as for [`Rankings::from_input`], reported
//! through the deserializer's error; unknown keys are skipped.

#![deny(clippy::indexing_slicing, clippy::string_slice)]

use super::data::Rankings;
use super::error::PlError;
use serde::Deserialize;
use serde::de::{self, DeserializeSeed, Deserializer, IgnoredAny, MapAccess, SeqAccess, Visitor};
use std::collections::HashMap;
use std::fmt;

/// How names become member ids while the rankings are read.
enum Names<'a> {
    /// `items` came first: ids are item indices.
    Items(&'a HashMap<&'a str, usize>),
    /// `rankings` came first: ids are positions in `list`, resolved later.
    Intern {
        ids: HashMap<String, usize>,
        list: Vec<String>,
    },
}

impl Names<'_> {
    fn id(&mut self, name: &str, ranking: usize) -> Result<usize, PlError> {
        match self {
            Names::Items(index) => index
                .get(name)
                .copied()
                .ok_or_else(|| PlError::UnknownItem {
                    ranking,
                    item: name.to_string(),
                }),
            Names::Intern { ids, list } => {
                if let Some(&id) = ids.get(name) {
                    return Ok(id);
                }
                let id = list.len();
                list.push(name.to_string());
                ids.insert(name.to_string(), id);
                Ok(id)
            }
        }
    }
}

/// Rankings as read: flat member ids with group and ranking ends.
#[derive(Default)]
struct Flat {
    members: Vec<u32>,
    group_ends: Vec<u32>,
    ranking_ends: Vec<u32>,
}

/// Where each ranking goes once read.
enum Sink<'a> {
    Direct(&'a mut Rankings),
    Buffer(&'a mut Flat),
}

struct Reader<'a, 'b> {
    names: &'b mut Names<'a>,
    sink: Sink<'b>,
    members: Vec<usize>,
    ends: Vec<usize>,
    ranking: usize,
}

impl Reader<'_, '_> {
    fn finish_ranking(&mut self) -> Result<(), PlError> {
        match &mut self.sink {
            Sink::Direct(set) => set.push_flat(&self.members, &self.ends, 1.0)?,
            Sink::Buffer(flat) => {
                let base = flat.members.len();
                if base + self.members.len() >= u32::MAX as usize {
                    return Err(PlError::TooLarge);
                }
                flat.members.extend(self.members.iter().map(|&i| i as u32));
                flat.group_ends
                    .extend(self.ends.iter().map(|&e| (base + e) as u32));
                flat.ranking_ends.push(flat.group_ends.len() as u32);
            }
        }
        self.members.clear();
        self.ends.clear();
        self.ranking += 1;
        Ok(())
    }
}

fn pl<E: de::Error>(e: PlError) -> E {
    E::custom(e)
}

/// `rankings`: a sequence of rankings.
struct RankingsSeed<'r, 'a, 'b>(&'r mut Reader<'a, 'b>);
/// One ranking: a sequence of groups.
struct RankingSeed<'r, 'a, 'b>(&'r mut Reader<'a, 'b>);
/// One group: a sequence of names.
struct GroupSeed<'r, 'a, 'b>(&'r mut Reader<'a, 'b>);
/// One name.
struct NameSeed<'r, 'a, 'b>(&'r mut Reader<'a, 'b>);

impl<'de> DeserializeSeed<'de> for RankingsSeed<'_, '_, '_> {
    type Value = ();
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_seq(self)
    }
}
impl<'de> Visitor<'de> for RankingsSeed<'_, '_, '_> {
    type Value = ();
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a list of rankings")
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
        while seq.next_element_seed(RankingSeed(self.0))?.is_some() {
            self.0.finish_ranking().map_err(pl)?;
        }
        Ok(())
    }
}

impl<'de> DeserializeSeed<'de> for RankingSeed<'_, '_, '_> {
    type Value = ();
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_seq(self)
    }
}
impl<'de> Visitor<'de> for RankingSeed<'_, '_, '_> {
    type Value = ();
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a ranking: a list of groups of item names")
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
        while seq.next_element_seed(GroupSeed(self.0))?.is_some() {
            let end = self.0.members.len();
            self.0.ends.push(end);
        }
        Ok(())
    }
}

impl<'de> DeserializeSeed<'de> for GroupSeed<'_, '_, '_> {
    type Value = ();
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_seq(self)
    }
}
impl<'de> Visitor<'de> for GroupSeed<'_, '_, '_> {
    type Value = ();
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a group: a list of item names")
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
        while seq.next_element_seed(NameSeed(self.0))?.is_some() {}
        Ok(())
    }
}

impl<'de> DeserializeSeed<'de> for NameSeed<'_, '_, '_> {
    type Value = ();
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_str(self)
    }
}
impl<'de> Visitor<'de> for NameSeed<'_, '_, '_> {
    type Value = ();
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("an item name")
    }
    fn visit_str<E: de::Error>(self, name: &str) -> Result<(), E> {
        let r = self.0.ranking;
        let id = self.0.names.id(name, r).map_err(pl)?;
        self.0.members.push(id);
        Ok(())
    }
}

#[derive(Deserialize)]
#[serde(field_identifier, rename_all = "lowercase")]
enum Field {
    Items,
    Rankings,
    Weights,
    #[serde(other)]
    Other,
}

struct InputVisitor;

impl<'de> Visitor<'de> for InputVisitor {
    type Value = Rankings;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("an object with items, rankings and weights")
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Rankings, A::Error> {
        let mut set: Option<Rankings> = None;
        let mut index_names: Vec<String> = Vec::new();
        let mut buffered: Option<(Flat, Vec<String>)> = None;
        let mut direct = false;
        let mut weights: Option<Option<Vec<f64>>> = None;
        while let Some(key) = map.next_key::<Field>()? {
            match key {
                Field::Items => {
                    if set.is_some() {
                        return Err(de::Error::duplicate_field("items"));
                    }
                    let items: Vec<String> = map.next_value()?;
                    index_names.clone_from(&items);
                    set = Some(Rankings::new(items).map_err(pl)?);
                }
                Field::Rankings => {
                    if direct || buffered.is_some() {
                        return Err(de::Error::duplicate_field("rankings"));
                    }
                    if let Some(target) = set.as_mut() {
                        let index: HashMap<&str, usize> = index_names
                            .iter()
                            .enumerate()
                            .map(|(i, s)| (s.as_str(), i))
                            .collect();
                        let mut names = Names::Items(&index);
                        let mut reader = Reader {
                            names: &mut names,
                            sink: Sink::Direct(target),
                            members: Vec::new(),
                            ends: Vec::new(),
                            ranking: 0,
                        };
                        map.next_value_seed(RankingsSeed(&mut reader))?;
                        direct = true;
                    } else {
                        let mut flat = Flat::default();
                        let mut names = Names::Intern {
                            ids: HashMap::new(),
                            list: Vec::new(),
                        };
                        let mut reader = Reader {
                            names: &mut names,
                            sink: Sink::Buffer(&mut flat),
                            members: Vec::new(),
                            ends: Vec::new(),
                            ranking: 0,
                        };
                        map.next_value_seed(RankingsSeed(&mut reader))?;
                        let list = match names {
                            Names::Intern { list, .. } => list,
                            Names::Items(_) => Vec::new(),
                        };
                        buffered = Some((flat, list));
                    }
                }
                Field::Weights => {
                    if weights.is_some() {
                        return Err(de::Error::duplicate_field("weights"));
                    }
                    weights = Some(map.next_value()?);
                }
                Field::Other => {
                    map.next_value::<IgnoredAny>()?;
                }
            }
        }
        let mut set = set.ok_or_else(|| de::Error::missing_field("items"))?;
        if let Some((flat, list)) = buffered {
            resolve(&mut set, &flat, &list).map_err(pl)?;
        } else if !direct {
            return Err(de::Error::missing_field("rankings"));
        }
        if let Some(Some(w)) = weights {
            set.set_weights(w).map_err(pl)?;
        }
        Ok(set)
    }
}

/// Push rankings read before the items, mapping interned names to item indices.
fn resolve(set: &mut Rankings, flat: &Flat, list: &[String]) -> Result<(), PlError> {
    let to_item: Vec<Option<usize>> = {
        let index: HashMap<&str, usize> = set
            .items()
            .iter()
            .enumerate()
            .map(|(i, s)| (s.as_str(), i))
            .collect();
        list.iter()
            .map(|s| index.get(s.as_str()).copied())
            .collect()
    };
    let (mut members, mut ends) = (Vec::new(), Vec::new());
    let (mut g, mut m) = (0usize, 0usize);
    for (r, &r_end) in flat.ranking_ends.iter().enumerate() {
        members.clear();
        ends.clear();
        let base = m;
        for &g_end in flat.group_ends.get(g..r_end as usize).unwrap_or(&[]) {
            for &id in flat.members.get(m..g_end as usize).unwrap_or(&[]) {
                let i = to_item.get(id as usize).copied().flatten().ok_or_else(|| {
                    PlError::UnknownItem {
                        ranking: r,
                        item: list.get(id as usize).cloned().unwrap_or_default(),
                    }
                })?;
                members.push(i);
            }
            m = g_end as usize;
            ends.push(m - base);
        }
        g = r_end as usize;
        set.push_flat(&members, &ends, 1.0)?;
    }
    Ok(())
}

impl<'de> Deserialize<'de> for Rankings {
    /// Reads the `{items, rankings, weights}` object (the fixture and `rb2 stats
    /// plackett-luce` input) streaming; see the module documentation.
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_map(InputVisitor)
    }
}
