//! The seed paper's two-part prompt: an instruction prompt that fixes what reconstruction needs,
//! around the user's task, with variation strategies so that N variations are N different videos.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;
use sha2::{Digest, Sha256};

use crate::error::{GenerateError, Result, toml_message};

/// The built-in prompts (`assets/prompts.toml`).
pub const BUILT_IN_PROMPTS: &str = include_str!("../assets/prompts.toml");

const PLACEHOLDERS: [&str; 5] = ["task", "person", "style", "tempo", "camera"];

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct PromptsFile {
    instruction: String,
    negative: String,
    variations: VariationLists,
    #[serde(default)]
    reword: Reword,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct VariationLists {
    person: Vec<String>,
    style: Vec<String>,
    tempo: Vec<String>,
    camera: Vec<String>,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct Reword {
    #[serde(default)]
    preambles: Vec<String>,
    #[serde(default)]
    replace: BTreeMap<String, String>,
}

/// One variation's choices, one entry of each list.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Variation {
    pub person: String,
    pub style: String,
    pub tempo: String,
    pub camera: String,
}

/// The prompts a job may send: the first, then one rewording per allowed safety retry.
#[derive(Debug, Clone, PartialEq)]
pub struct JobPrompts {
    pub prompt: String,
    pub negative_prompt: String,
    pub rewordings: Vec<String>,
}

/// A validated prompts file: instruction template, negative prompt, variation lists, rewording.
#[derive(Debug, Clone)]
pub struct Prompts {
    file: PromptsFile,
}

impl Prompts {
    pub fn built_in() -> Self {
        match Self::parse(BUILT_IN_PROMPTS, Path::new("<built-in prompts>")) {
            Ok(prompts) => prompts,
            Err(e) => unreachable!("the built-in prompts are checked by a test: {e}"),
        }
    }

    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| GenerateError::file(path, format!("cannot read: {e}"), "pass an existing prompts TOML"))?;
        Self::parse(&text, path)
    }

    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        let hint = "start from `understudy generate --dump-prompts`";
        let file: PromptsFile = toml::from_str(text)
            .map_err(|e| GenerateError::file(path, format!("not a prompts file: {}", toml_message(text, &e)), hint))?;
        check_template(&file.instruction, path)?;
        let lists = &file.variations;
        for (name, list) in
            [("person", &lists.person), ("style", &lists.style), ("tempo", &lists.tempo), ("camera", &lists.camera)]
        {
            if list.is_empty() || list.iter().any(|entry| entry.trim().is_empty()) {
                return Err(GenerateError::file(
                    path,
                    format!("variations.{name} must list at least one non-empty entry"),
                    hint,
                ));
            }
        }
        Ok(Self { file })
    }

    /// How many variations differ from each other before the lists repeat.
    pub fn distinct_variations(&self) -> usize {
        self.lengths().iter().product()
    }

    fn lengths(&self) -> [usize; 4] {
        let v = &self.file.variations;
        [v.person.len(), v.style.len(), v.tempo.len(), v.camera.len()]
    }

    /// Variation `index` (1-based) of `task`. With pairwise coprime list lengths each list advances
    /// by one per variation (neighbours differ in everything); otherwise the choices count in mixed
    /// radix. Either way the first [`Prompts::distinct_variations`] are pairwise different.
    pub fn variation(&self, task: &str, index: u32) -> Variation {
        let lengths = self.lengths();
        let total = self.distinct_variations() as u64;
        let combo = (task_offset(task) + u64::from(index.saturating_sub(1))) % total;
        let digits: [usize; 4] = if pairwise_coprime(&lengths) {
            lengths.map(|n| (combo % n as u64) as usize)
        } else {
            let mut rest = combo;
            lengths.map(|n| {
                let digit = (rest % n as u64) as usize;
                rest /= n as u64;
                digit
            })
        };
        let v = &self.file.variations;
        Variation {
            person: v.person[digits[0]].clone(),
            style: v.style[digits[1]].clone(),
            tempo: v.tempo[digits[2]].clone(),
            camera: v.camera[digits[3]].clone(),
        }
    }

    /// The prompts of variation `index` of `task`, with `rewordings` alternatives for safety retries.
    pub fn job_prompts(&self, task: &str, index: u32, rewordings: usize) -> JobPrompts {
        let task = task.trim().trim_end_matches('.');
        let prompt = self.render(task, &self.variation(task, index));
        let rewordings = (1..=rewordings)
            .map(|attempt| {
                let softened = self.soften(task);
                // Each retry also changes who is filmed: a refusal is sometimes about the person.
                let variation = self.variation(task, index + attempt as u32 * self.lengths()[0] as u32 / 2 + 1);
                let rendered = self.render(&softened, &variation);
                match self.file.reword.preambles.get((attempt - 1) % self.file.reword.preambles.len().max(1)) {
                    Some(preamble) => format!("{} {rendered}", preamble.trim()),
                    None => rendered,
                }
            })
            .collect();
        JobPrompts { prompt, negative_prompt: squash(&self.file.negative), rewordings }
    }

    fn render(&self, task: &str, variation: &Variation) -> String {
        let filled = squash(&self.file.instruction)
            .replace("{task}", &capitalize(task))
            .replace("{person}", &variation.person)
            .replace("{style}", &variation.style)
            .replace("{tempo}", &variation.tempo)
            .replace("{camera}", &variation.camera);
        squash(&filled)
    }

    /// `task` with the rewording table's whole words replaced.
    fn soften(&self, task: &str) -> String {
        let replace = &self.file.reword.replace;
        let mut out = String::with_capacity(task.len());
        let mut word = String::new();
        let flush = |word: &mut String, out: &mut String| {
            if !word.is_empty() {
                match replace.get(&word.to_lowercase()) {
                    Some(softer) => out.push_str(softer),
                    None => out.push_str(word),
                }
                word.clear();
            }
        };
        for c in task.chars() {
            if c.is_alphanumeric() || c == '\'' || c == '-' {
                word.push(c);
            } else {
                flush(&mut word, &mut out);
                out.push(c);
            }
        }
        flush(&mut word, &mut out);
        out
    }
}

fn check_template(template: &str, path: &Path) -> Result<()> {
    let hint = format!("the instruction may use {}", PLACEHOLDERS.map(|p| format!("{{{p}}}")).join(", "));
    let mut rest = template;
    while let Some(start) = rest.find('{') {
        let after = &rest[start + 1..];
        let Some(end) = after.find('}') else {
            return Err(GenerateError::file(path, "instruction: a `{` is never closed", hint));
        };
        let name = &after[..end];
        if !PLACEHOLDERS.contains(&name) {
            return Err(GenerateError::file(path, format!("instruction: unknown placeholder {{{name}}}"), hint));
        }
        rest = &after[end + 1..];
    }
    if !template.contains("{task}") {
        return Err(GenerateError::file(path, "instruction: {task} is missing, so the task would never be sent", hint));
    }
    Ok(())
}

/// Whitespace runs (the TOML's line continuations, indentation) become single spaces.
fn squash(text: &str) -> String {
    text.split_whitespace().collect::<Vec<_>>().join(" ")
}

fn capitalize(text: &str) -> String {
    let mut chars = text.chars();
    match chars.next() {
        Some(first) => first.to_uppercase().chain(chars).collect(),
        None => String::new(),
    }
}

fn task_offset(task: &str) -> u64 {
    let digest = Sha256::digest(task.trim().to_lowercase().as_bytes());
    u64::from_le_bytes([digest[0], digest[1], digest[2], digest[3], digest[4], digest[5], digest[6], digest[7]])
}

fn pairwise_coprime(lengths: &[usize]) -> bool {
    fn gcd(a: usize, b: usize) -> usize {
        if b == 0 { a } else { gcd(b, a % b) }
    }
    lengths.iter().enumerate().all(|(i, &a)| lengths[i + 1..].iter().all(|&b| gcd(a, b) == 1))
}

#[cfg(test)]
mod tests {
    use std::collections::HashSet;

    use super::*;

    const TASK: &str = "a person picks up a box and puts it on a table";

    #[test]
    fn ten_variations_are_ten_different_prompts_that_keep_the_instruction() {
        let prompts = Prompts::built_in();
        let all: Vec<JobPrompts> = (1..=10).map(|i| prompts.job_prompts(TASK, i, 2)).collect();
        let distinct: HashSet<&str> = all.iter().map(|p| p.prompt.as_str()).collect();
        assert_eq!(distinct.len(), 10);
        let variations: Vec<Variation> = (1..=10).map(|i| prompts.variation(TASK, i)).collect();
        for pair in variations.windows(2) {
            assert!(pair[0].person != pair[1].person && pair[0].style != pair[1].style);
            assert!(pair[0].tempo != pair[1].tempo && pair[0].camera != pair[1].camera);
        }
        let cameras: HashSet<&str> = variations.iter().map(|v| v.camera.as_str()).collect();
        assert_eq!(cameras.len(), 4);
        for p in &all {
            assert!(p.prompt.contains("A person picks up a box and puts it on a table."), "{}", p.prompt);
            assert!(p.prompt.contains("whole body, from head to feet, stays inside the frame"));
            assert!(p.prompt.contains("static camera") && !p.prompt.contains('{') && !p.prompt.contains("  "));
            assert!(p.negative_prompt.starts_with("camera motion, zoom"));
        }
        assert_eq!(prompts.distinct_variations(), 7 * 5 * 3 * 4);
    }

    #[test]
    fn the_same_task_and_index_give_the_same_prompt_and_tasks_start_at_different_people() {
        let prompts = Prompts::built_in();
        assert_eq!(prompts.job_prompts(TASK, 3, 1), prompts.job_prompts(TASK, 3, 1));
        let firsts: HashSet<String> = ["a person boxes", "a person waves", "a person sits down", "a person jumps"]
            .iter()
            .map(|t| prompts.variation(t, 1).person)
            .collect();
        assert!(firsts.len() >= 2, "{firsts:?}");
    }

    #[test]
    fn rewordings_soften_the_task_change_the_person_and_lead_with_a_preamble() {
        let prompts = Prompts::built_in();
        let p = prompts.job_prompts("a man punches a heavy bag and kicks it", 1, 2);
        assert_eq!(p.rewordings.len(), 2);
        let first = &p.rewordings[0];
        assert!(first.starts_with("A harmless, everyday activity"), "{first}");
        assert!(first.contains("A man throws practice jabs at a heavy bag and does practice kicks at it"), "{first}");
        assert!(p.rewordings[1].starts_with("A friendly instructional video"));
        assert_ne!(prompts.variation("x", 1).person, prompts.variation("x", 1 + 3 + 1).person);
        assert_ne!(p.rewordings[0], p.rewordings[1]);
    }

    #[test]
    fn a_bad_template_names_the_file_and_the_placeholder() {
        let text = BUILT_IN_PROMPTS.replace("{tempo}", "{speed}");
        let err = Prompts::parse(&text, Path::new("mine.toml")).unwrap_err();
        assert_eq!(err.to_string(), "mine.toml: instruction: unknown placeholder {speed}");
        let text = BUILT_IN_PROMPTS.replace("{task}. ", "");
        let err = Prompts::parse(&text, Path::new("mine.toml")).unwrap_err();
        assert!(err.to_string().contains("{task} is missing"), "{err}");
        let text = BUILT_IN_PROMPTS.replace("camera = [", "cameras = [");
        let err = Prompts::parse(&text, Path::new("mine.toml")).unwrap_err();
        assert!(err.to_string().starts_with("mine.toml: not a prompts file"), "{err}");
    }

    #[test]
    fn lists_without_coprime_lengths_still_give_distinct_variations() {
        let text = BUILT_IN_PROMPTS.replace(
            "  \"at a quick but controlled pace\",\n",
            "  \"at a quick but controlled pace\",\n  \"very slowly\",\n",
        );
        let prompts = Prompts::parse(&text, Path::new("four-tempos.toml")).unwrap();
        let n = prompts.distinct_variations() as u32;
        assert_eq!(n, 7 * 5 * 4 * 4);
        let all: HashSet<Variation> = (1..=n).map(|i| prompts.variation(TASK, i)).collect();
        assert_eq!(all.len(), n as usize);
    }
}
