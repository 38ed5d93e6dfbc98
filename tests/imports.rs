//! The import graph between the files of src/: every `use` and every path in code
//! (`super::parquet::to_csv(...)`, `crate::model::step::step`, `Scale::Full`, a name a `pub
//! use` brings in), in macros' tokens and in unit tests, is followed through `super::`,
//! `self::`, `crate::`, the names a module imports and the `pub use` re-exports to the file
//! that defines the name. A `pub use` alone is no arrow: the files that name it through the
//! re-export reach the defining file. A
//! file's inline modules (its unit tests included) count as that file. No two files may reach
//! each other: a circle between files is a folder whose halves import each other, and the
//! shapes they share belong in a leaf module of the folder.
//!
//! `CUMULEARN_IMPORTS_SRC=<dir>` runs the same test on another tree's src/ (a checkout of an
//! older commit, to give its figures and circles).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use proc_macro2::{TokenStream, TokenTree};
use syn::visit::Visit;

/// Circles still open on branches not yet merged, each named by its files (relative to src/):
/// a circle passes while its files are all in one entry. An entry that no circle meets any
/// more fails the test, so that the list only shrinks.
const KNOWN: &[(&[&str], &str)] = &[];

/// A module: the file it is written in, where its child files lie, and what it names.
#[derive(Default)]
struct Module {
    file: usize,
    parent: Option<usize>,
    children: BTreeMap<String, usize>,
    /// Names of the items defined here (types, functions, constants, traits, macros).
    items: BTreeSet<String>,
    /// `use` imports by the name they bring in, and glob imports.
    imports: BTreeMap<String, Vec<String>>,
    globs: Vec<Vec<String>>,
    /// Every path to resolve: private imports and the paths in code.
    refs: Vec<Vec<String>>,
}

/// What a path names: a module, or an item defined in a file (the name it has there).
#[derive(Clone, Debug, PartialEq)]
enum Target {
    Module(usize),
    Item(usize, String),
}

struct Graph {
    files: Vec<String>,
    modules: Vec<Module>,
}

/// The paths of a use tree, each with the name it brings in (`None` for a glob).
fn use_paths(tree: &syn::UseTree, prefix: &mut Vec<String>, out: &mut Vec<(Vec<String>, Option<String>)>) {
    match tree {
        syn::UseTree::Path(p) => {
            prefix.push(p.ident.to_string());
            use_paths(&p.tree, prefix, out);
            prefix.pop();
        }
        syn::UseTree::Name(n) if n.ident == "self" => out.push((prefix.clone(), prefix.last().cloned())),
        syn::UseTree::Name(n) => {
            let mut p = prefix.clone();
            p.push(n.ident.to_string());
            out.push((p, Some(n.ident.to_string())));
        }
        syn::UseTree::Rename(r) => {
            let mut p = prefix.clone();
            if r.ident != "self" {
                p.push(r.ident.to_string());
            }
            out.push((p, Some(r.rename.to_string())));
        }
        syn::UseTree::Glob(_) => out.push((prefix.clone(), None)),
        syn::UseTree::Group(g) => g.items.iter().for_each(|t| use_paths(t, prefix, out)),
    }
}

/// `a::b::c` runs in a macro's tokens.
fn token_paths(tokens: TokenStream, out: &mut Vec<Vec<String>>) {
    let tokens: Vec<TokenTree> = tokens.into_iter().collect();
    let mut i = 0;
    while i < tokens.len() {
        if let TokenTree::Group(g) = &tokens[i] {
            token_paths(g.stream(), out);
        }
        let mut path = Vec::new();
        let mut j = i;
        while let TokenTree::Ident(id) = &tokens[j] {
            path.push(id.to_string());
            let colons = |k: usize| matches!(tokens.get(k), Some(TokenTree::Punct(p)) if p.as_char() == ':');
            if colons(j + 1) && colons(j + 2) && j + 3 < tokens.len() {
                j += 3;
            } else {
                break;
            }
        }
        let leading = i >= 2 && matches!(&tokens[i - 1], TokenTree::Punct(p) if p.as_char() == ':');
        if path.len() >= 2 && !leading {
            out.push(path);
        }
        i = j.max(i) + 1;
    }
}

/// Collects one module's imports and paths (not those of its inline modules, which are
/// modules of their own).
struct Collect<'a> {
    m: &'a mut Module,
}

impl<'ast> Visit<'ast> for Collect<'_> {
    fn visit_item_use(&mut self, u: &'ast syn::ItemUse) {
        if u.leading_colon.is_some() {
            return;
        }
        let mut out = Vec::new();
        use_paths(&u.tree, &mut Vec::new(), &mut out);
        // A `pub use` re-exports: it is an arrow where the file's own code names what it brings.
        let private = matches!(u.vis, syn::Visibility::Inherited);
        for (path, name) in out {
            match name {
                Some(n) => {
                    self.m.imports.insert(n, path.clone());
                }
                None => self.m.globs.push(path.clone()),
            }
            if private {
                self.m.refs.push(path);
            }
        }
    }

    fn visit_path(&mut self, p: &'ast syn::Path) {
        if p.leading_colon.is_none() {
            self.m.refs.push(p.segments.iter().map(|s| s.ident.to_string()).collect());
        }
        syn::visit::visit_path(self, p);
    }

    fn visit_macro(&mut self, mac: &'ast syn::Macro) {
        token_paths(mac.tokens.clone(), &mut self.m.refs);
        syn::visit::visit_macro(self, mac);
    }

    fn visit_item_mod(&mut self, _: &'ast syn::ItemMod) {}
}

fn item_name(item: &syn::Item) -> Option<String> {
    Some(match item {
        syn::Item::Const(i) => i.ident.to_string(),
        syn::Item::Enum(i) => i.ident.to_string(),
        syn::Item::Fn(i) => i.sig.ident.to_string(),
        syn::Item::Macro(i) => i.ident.as_ref()?.to_string(),
        syn::Item::Static(i) => i.ident.to_string(),
        syn::Item::Struct(i) => i.ident.to_string(),
        syn::Item::Trait(i) => i.ident.to_string(),
        syn::Item::TraitAlias(i) => i.ident.to_string(),
        syn::Item::Type(i) => i.ident.to_string(),
        syn::Item::Union(i) => i.ident.to_string(),
        _ => return None,
    })
}

impl Graph {
    /// The crate rooted at `src/lib.rs`.
    fn load(src: &Path) -> Graph {
        let mut g = Graph { files: Vec::new(), modules: Vec::new() };
        g.load_file(src, &src.join("lib.rs"), src.to_path_buf(), None, None);
        g
    }

    /// Adds the module of `path` (its children's files in `dir`), as child `name` of `parent`.
    fn load_file(&mut self, src: &Path, path: &Path, dir: PathBuf, parent: Option<usize>, name: Option<&str>) {
        let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let file = syn::parse_file(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        self.files.push(path.strip_prefix(src).unwrap().display().to_string());
        let f = self.files.len() - 1;
        let m = self.new_module(f, parent, name);
        self.load_items(src, &file.items, m, dir);
    }

    fn new_module(&mut self, file: usize, parent: Option<usize>, name: Option<&str>) -> usize {
        self.modules.push(Module { file, parent, ..Default::default() });
        let m = self.modules.len() - 1;
        if let (Some(p), Some(n)) = (parent, name) {
            self.modules[p].children.insert(n.to_string(), m);
        }
        m
    }

    fn load_items(&mut self, src: &Path, items: &[syn::Item], m: usize, dir: PathBuf) {
        for item in items {
            if let Some(n) = item_name(item) {
                self.modules[m].items.insert(n);
            }
            match item {
                syn::Item::Mod(im) => {
                    let name = im.ident.to_string();
                    match &im.content {
                        Some((_, inner)) => {
                            let file = self.modules[m].file;
                            let child = self.new_module(file, Some(m), Some(&name));
                            self.load_items(src, inner, child, dir.join(&name));
                        }
                        None => {
                            let flat = dir.join(format!("{name}.rs"));
                            let (path, child_dir) = if flat.exists() {
                                (flat, dir.join(&name))
                            } else {
                                (dir.join(&name).join("mod.rs"), dir.join(&name))
                            };
                            self.load_file(src, &path, child_dir, Some(m), Some(&name));
                        }
                    }
                }
                _ => Collect { m: &mut self.modules[m] }.visit_item(item),
            }
        }
    }

    /// What `name` names in module `m`: a child module, an item of its own, or what it imports.
    fn lookup(&self, m: usize, name: &str, depth: u32) -> Option<Target> {
        if depth > 32 {
            return None;
        }
        let module = &self.modules[m];
        if let Some(&c) = module.children.get(name) {
            return Some(Target::Module(c));
        }
        if module.items.contains(name) {
            return Some(Target::Item(module.file, name.to_string()));
        }
        if let Some(path) = module.imports.get(name) {
            return self.resolve(m, path, depth + 1);
        }
        module.globs.iter().find_map(|glob| match self.resolve(m, glob, depth + 1)? {
            Target::Module(g) if g != m => self.lookup(g, name, depth + 1),
            _ => None,
        })
    }

    /// What `path`, written in module `m`, names; `None` for another crate's (or a local) name.
    fn resolve(&self, m: usize, path: &[String], depth: u32) -> Option<Target> {
        let (first, rest) = path.split_first()?;
        let mut at = match first.as_str() {
            "crate" => Target::Module(0),
            "self" => Target::Module(m),
            "super" => Target::Module(self.modules[m].parent?),
            "Self" => return None,
            name => self.lookup(m, name, depth)?,
        };
        for seg in rest {
            at = match at {
                Target::Module(c) if seg == "super" => Target::Module(self.modules[c].parent?),
                Target::Module(c) => self.lookup(c, seg, depth + 1)?,
                // A variant, method or associated item: the file is the item's.
                item @ Target::Item(..) => return Some(item),
            };
        }
        Some(at)
    }

    /// Arrows between files, each with the names it carries.
    fn arrows(&self) -> BTreeMap<(usize, usize), BTreeSet<String>> {
        let mut arrows: BTreeMap<(usize, usize), BTreeSet<String>> = BTreeMap::new();
        for (m, module) in self.modules.iter().enumerate() {
            for path in &module.refs {
                let to = match self.resolve(m, path, 0) {
                    Some(Target::Item(f, name)) => Some((f, name)),
                    _ => None,
                };
                // A glob brings in a module's names: an arrow to the module's own file.
                let glob = module.globs.contains(path);
                let to = match (to, glob, self.resolve(m, path, 0)) {
                    (None, true, Some(Target::Module(g))) => Some((self.modules[g].file, "*".to_string())),
                    (to, ..) => to,
                };
                if let Some((f, name)) = to.filter(|(f, _)| *f != module.file) {
                    arrows.entry((module.file, f)).or_default().insert(name);
                }
            }
        }
        arrows
    }

    /// The circles: groups of two files or more that all reach each other, with their arrows.
    fn circles(&self) -> Vec<Circle> {
        let arrows = self.arrows();
        let n = self.files.len();
        let mut reach = vec![vec![false; n]; n];
        for &(a, b) in arrows.keys() {
            reach[a][b] = true;
        }
        // Warshall's closure: i reaches j through k.
        for k in 0..n {
            let via = reach[k].clone();
            for row in reach.iter_mut().filter(|row| row[k]) {
                row.iter_mut().zip(&via).for_each(|(r, v)| *r |= v);
            }
        }
        let mut seen = vec![false; n];
        let mut circles = Vec::new();
        for i in 0..n {
            if seen[i] {
                continue;
            }
            let members: Vec<usize> = (0..n).filter(|&j| j == i || (reach[i][j] && reach[j][i])).collect();
            members.iter().for_each(|&j| seen[j] = true);
            if members.len() > 1 {
                let mut files: Vec<String> = members.iter().map(|&j| self.files[j].clone()).collect();
                files.sort();
                let inside = arrows
                    .iter()
                    .filter(|((a, b), _)| members.contains(a) && members.contains(b))
                    .map(|((a, b), names)| {
                        let names: Vec<&str> = names.iter().map(String::as_str).collect();
                        format!("{} -> {} ({})", self.files[*a], self.files[*b], names.join(", "))
                    })
                    .collect();
                circles.push(Circle { files, arrows: inside });
            }
        }
        circles
    }
}

struct Circle {
    files: Vec<String>,
    arrows: Vec<String>,
}

impl std::fmt::Display for Circle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "circle of {}:", self.files.join(", "))?;
        self.arrows.iter().try_for_each(|a| writeln!(f, "    {a}"))
    }
}

#[test]
fn no_circle_between_files() {
    let src = std::env::var_os("CUMULEARN_IMPORTS_SRC")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("src"));
    let g = Graph::load(&src);
    let circles = g.circles();
    println!(
        "{}: {} files, {} arrows between them, {} circles",
        src.display(),
        g.files.len(),
        g.arrows().len(),
        circles.len()
    );
    circles.iter().for_each(|c| print!("{c}"));
    assert!(g.files.len() > 60 && g.arrows().len() > 200, "the graph was read: {} files", g.files.len());
    let known = |c: &Circle| KNOWN.iter().find(|(files, _)| c.files.iter().all(|f| files.contains(&f.as_str())));
    let new: Vec<String> = circles.iter().filter(|c| known(c).is_none()).map(|c| c.to_string()).collect();
    assert!(
        new.is_empty(),
        "circles between files: move the shapes both sides use to a leaf module of the folder\n{}",
        new.concat()
    );
    let gone: Vec<&str> = KNOWN
        .iter()
        .filter(|(files, _)| !circles.iter().any(|c| c.files.iter().all(|f| files.contains(&f.as_str()))))
        .map(|(_, why)| *why)
        .collect();
    assert!(gone.is_empty(), "circles of KNOWN no longer found: remove them from KNOWN in tests/imports.rs: {gone:?}");
}

/// A small crate with each kind of arrow: a child's `super::` name, a name re-exported by
/// `pub use`, an inline path in a unit test and in a macro's tokens, and a glob.
#[test]
fn every_kind_of_path_is_followed_to_the_file_that_defines_it() {
    let dir = tempfile::tempdir().unwrap();
    let write = |path: &str, text: &str| {
        let p = dir.path().join(path);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, text).unwrap();
    };
    write("lib.rs", "pub mod a;\npub mod low;\npub mod glob;\npub mod face;\n");
    // A folder whose mod.rs only re-exports: no arrow from it to its child, none back.
    write("face/mod.rs", "mod inner;\npub use inner::Thing;\npub struct Shared;\n");
    write("face/inner.rs", "pub struct Thing(pub super::Shared);\n");
    write("a/mod.rs", "mod b;\npub use b::Shape;\npub struct Group;\npub fn f() -> Shape { b::make() }\n");
    write("a/b.rs", "use super::Group;\npub struct Shape;\npub fn make() -> Shape { Shape }\n");
    write(
        "low.rs",
        "pub fn g() {}\n#[cfg(test)]\nmod tests {\n    #[test]\n    fn t() { let _ = crate::a::Shape; }\n}\n",
    );
    write("glob.rs", "use crate::low::*;\npub fn h() { println!(\"{:?}\", crate::a::f()); }\n");
    let g = Graph::load(dir.path());
    let file = |name: &str| g.files.iter().position(|f| f == name).unwrap();
    let arrows = g.arrows();
    let names = |a: &str, b: &str| arrows.get(&(file(a), file(b))).cloned().unwrap_or_default();
    assert_eq!(names("a/b.rs", "a/mod.rs"), BTreeSet::from(["Group".to_string()]));
    assert_eq!(names("a/mod.rs", "a/b.rs"), BTreeSet::from(["Shape".to_string(), "make".to_string()]));
    // The unit test's path through the re-export reaches the defining file, not a/mod.rs.
    assert_eq!(names("low.rs", "a/b.rs"), BTreeSet::from(["Shape".to_string()]));
    assert!(names("low.rs", "a/mod.rs").is_empty());
    assert_eq!(names("glob.rs", "low.rs"), BTreeSet::from(["*".to_string()]));
    assert_eq!(names("glob.rs", "a/mod.rs"), BTreeSet::from(["f".to_string()]));
    assert!(names("face/mod.rs", "face/inner.rs").is_empty());
    assert_eq!(names("face/inner.rs", "face/mod.rs"), BTreeSet::from(["Shared".to_string()]));
    let circles = g.circles();
    assert_eq!(circles.len(), 1);
    assert_eq!(circles[0].files, ["a/b.rs", "a/mod.rs"]);
}
