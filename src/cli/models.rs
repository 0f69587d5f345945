//! Turning a resolved models.toml into the planner's roles: the one place
//! that builds model adapters.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::Context as _;

use dreamscope::judge::LlmJudge;
use dreamscope::llm::cassette::{Cassette, CassetteFile};
use dreamscope::llm::config::{ModelsConfig, PromptStyle, ProviderKind, RoleName, RoleSpec};
use dreamscope::llm::params::{RequestParams, TokenLimitParam};
use dreamscope::llm::{
    Anthropic, AnthropicConfig, ChatModel, OpenAiCompatible, OpenAiConfig, Price, ProviderLimits,
};
use dreamscope::planner::llm_roles::{LlmPolicy, LlmRefiner, LlmReward, LlmRole, LlmWorldModel};
use dreamscope::planner::prompts::{Prompts, Sight};
use dreamscope::planner::{RoleDescriptions, Roles, offline};

/// Reads `--models FILE` (or the environment's shortcuts) into per-role specs.
pub fn load(path: Option<&Path>, offline_flag: bool) -> anyhow::Result<ModelsConfig> {
    if offline_flag {
        return Ok(ModelsConfig::offline());
    }
    let env = |name: &str| std::env::var(name).ok();
    let text;
    let file = match path {
        Some(p) => {
            text = std::fs::read_to_string(p)
                .with_context(|| format!("cannot read the models file {}", p.display()))?;
            Some((text.as_str(), p))
        }
        None => None,
    };
    let config = ModelsConfig::load(file, &env)?;
    // Whatever command loads models, their keys and URL passwords are masked
    // in its every output from here on.
    super::replay::masker_for(&config);
    Ok(config)
}

struct Builder {
    limits: ProviderLimits,
    cassettes: HashMap<PathBuf, Arc<CassetteFile>>,
}

impl Builder {
    fn live(&self, spec: &RoleSpec, kind: ProviderKind) -> anyhow::Result<Arc<dyn ChatModel>> {
        let model = spec.model.clone().unwrap_or_default();
        let base = spec
            .base_url
            .clone()
            .or_else(|| kind.default_base_url().map(str::to_string))
            .unwrap_or_default();
        let price = spec.prices.map(|(i, o)| Price::new(i, o));
        let key = spec.api_key.clone();
        let limiter = self.limits.limiter_with(&base, spec.max_concurrency);
        Ok(match kind {
            ProviderKind::Anthropic => {
                let mut c = AnthropicConfig::new(model);
                c.base_url = base;
                c.api_key = key;
                c.timeout = spec.timeout;
                c.max_retries = spec.max_retries;
                c.limiter = limiter;
                if price.is_some() {
                    c.price = price;
                }
                Arc::new(Anthropic::new(c)?)
            }
            _ => {
                let mut c = OpenAiConfig::new(base, model);
                c.api_key = key;
                c.timeout = spec.timeout;
                c.max_retries = spec.max_retries;
                c.image_detail = Some(spec.detail);
                c.params =
                    RequestParams::resolve(&c.model, spec.token_limit_param, spec.send_temperature);
                c.n_supported = spec.n_supported;
                c.limiter = limiter;
                if price.is_some() {
                    c.price = price;
                }
                Arc::new(OpenAiCompatible::new(c)?)
            }
        })
    }

    fn model(&mut self, spec: &RoleSpec) -> anyhow::Result<Arc<dyn ChatModel>> {
        match (&spec.provider, &spec.cassette) {
            (ProviderKind::Cassette, Some(cassette)) => {
                let file = match self.cassettes.get(&cassette.path) {
                    Some(f) => f.clone(),
                    None => {
                        let f = match cassette.record_provider {
                            Some(_) => CassetteFile::open(&cassette.path)?,
                            None => CassetteFile::open_existing(&cassette.path)?,
                        };
                        self.cassettes.insert(cassette.path.clone(), f.clone());
                        f
                    }
                };
                let name = spec.model.clone().unwrap_or_default();
                Ok(Arc::new(match cassette.record_provider {
                    Some(kind) => Cassette::record(file, name, self.live(spec, kind)?),
                    None => Cassette::replay(file, name),
                }))
            }
            (kind, _) => self.live(spec, *kind),
        }
    }
}

/// The picture a role's model gets: none for a text-only model.
/// The output limit of a reward sample unless configured, as the paper's
/// reference code sets it: a verdict with short thoughts fits, and N samples
/// a trajectory cost a quarter of the other roles' limit.
const REWARD_MAX_TOKENS: u32 = 256;

/// Whether the role's limit also pays for hidden reasoning
/// (`max_completion_tokens`): 256 tokens could all go to thinking there,
/// leaving no verdict, so such a role keeps the general limit.
fn spends_tokens_thinking(spec: &RoleSpec) -> bool {
    let model = spec.model.as_deref().unwrap_or_default();
    RequestParams::resolve(model, spec.token_limit_param, spec.send_temperature).token_limit
        == TokenLimitParam::MaxCompletionTokens
}

fn sight(spec: &RoleSpec) -> Sight {
    match (spec.vision, spec.som) {
        (false, _) => Sight::TextOnly,
        (true, true) => Sight::SetOfMark,
        (true, false) => Sight::Screenshot,
    }
}

/// Builds each role's model once, sharing limits and cassettes between them.
pub struct RoleModels<'c> {
    config: &'c ModelsConfig,
    prompts: Arc<Prompts>,
    builder: Builder,
}

impl<'c> RoleModels<'c> {
    pub fn new(config: &'c ModelsConfig, prompts: Arc<Prompts>) -> RoleModels<'c> {
        RoleModels {
            config,
            prompts,
            builder: Builder {
                limits: ProviderLimits::new(),
                cassettes: HashMap::new(),
            },
        }
    }

    /// `None` where the config says the role is offline.
    pub fn llm(&mut self, role: RoleName) -> anyhow::Result<Option<LlmRole>> {
        if self.config.is_offline(role) {
            return Ok(None);
        }
        let Some(spec) = self.config.role(role) else {
            return Ok(None);
        };
        let model = self
            .builder
            .model(spec)
            .with_context(|| format!("cannot set up the {role} model"))?;
        let mut r = LlmRole::new(model, self.prompts.clone());
        r.detail = spec.detail;
        if let Some(t) = spec.temperature {
            r.temperature = t;
        }
        // A grade is one careful answer, not a sample.
        if role == RoleName::Judge && spec.temperature.is_none() {
            r.temperature = 0.0;
        }
        if role == RoleName::Reward && !spends_tokens_thinking(spec) {
            r.max_tokens = REWARD_MAX_TOKENS;
        }
        if let Some(m) = spec.max_tokens {
            r.max_tokens = m;
        }
        r.dreamer_style = spec.prompt == PromptStyle::Dreamer;
        r.sight = sight(spec);
        Ok(Some(r))
    }

    /// `provider:model` of a role, or `offline`; a judge without a section
    /// of its own says it is the reward's model.
    pub fn describe(&self, role: RoleName) -> String {
        let said = self
            .config
            .role(role)
            .map(RoleSpec::describe)
            .unwrap_or_else(|| "offline".into());
        if role == RoleName::Judge && self.config.judge_from_reward {
            format!("{said} (the reward's model: no [judge] section)")
        } else {
            said
        }
    }
}

/// The four planning roles: offline where the config says so, else backed
/// by their models with the shared prompts.
pub fn roles(config: &ModelsConfig, prompts: Arc<Prompts>) -> anyhow::Result<Roles> {
    let mut models = RoleModels::new(config, prompts);
    let offline_roles = offline::roles()?;
    let names = RoleDescriptions {
        policy: models.describe(RoleName::Policy),
        refiner: models.describe(RoleName::Refiner),
        world_model: models.describe(RoleName::WorldModel),
        reward: models.describe(RoleName::Reward),
        judge: models.describe(RoleName::Judge),
    };
    Ok(Roles {
        policy: match models.llm(RoleName::Policy)? {
            Some(r) => Arc::new(LlmPolicy(r)),
            None => offline_roles.policy.clone(),
        },
        refiner: match models.llm(RoleName::Refiner)? {
            Some(r) => Arc::new(LlmRefiner(r)),
            None => offline_roles.refiner.clone(),
        },
        world_model: match models.llm(RoleName::WorldModel)? {
            Some(r) => Arc::new(LlmWorldModel(r)),
            None => offline_roles.world_model.clone(),
        },
        reward: match models.llm(RoleName::Reward)? {
            Some(r) => Arc::new(LlmReward(r)),
            None => offline_roles.reward.clone(),
        },
        judge: match models.llm(RoleName::Judge)? {
            Some(r) => Arc::new(LlmJudge::new(r)),
            None => offline_roles.judge.clone(),
        },
        describe: names,
        som: [
            RoleName::Policy,
            RoleName::Refiner,
            RoleName::WorldModel,
            RoleName::Reward,
        ]
        .into_iter()
        .any(|r| {
            !config.is_offline(r) && config.role(r).is_some_and(|s| sight(s) == Sight::SetOfMark)
        }),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits(text: &str) -> (u32, u32) {
        let env = |_: &str| None;
        let config = ModelsConfig::from_toml(text, Path::new("models.toml"), &env).unwrap();
        let mut models = RoleModels::new(&config, Arc::new(Prompts::default()));
        let mut limit = |role| models.llm(role).unwrap().expect("a model role").max_tokens;
        (limit(RoleName::Reward), limit(RoleName::Policy))
    }

    const LOCAL: &str = "[default]\nprovider = \"openai\"\nbase_url = \"http://127.0.0.1:9/v1\"\n";

    #[test]
    fn reward_samples_get_the_reference_s_256_tokens_unless_configured() {
        assert_eq!(limits(&format!("{LOCAL}model = \"gpt-4o\"\n")), (256, 1024));
        assert_eq!(
            limits(&format!(
                "{LOCAL}model = \"gpt-4o\"\n[reward]\nmax_tokens = 600\n"
            )),
            (600, 1024),
            "a configured limit wins"
        );
        assert_eq!(
            limits(&format!("{LOCAL}model = \"o4-mini\"\n")),
            (1024, 1024),
            "a limit that also pays for hidden reasoning is not cut to 256"
        );
    }
}
