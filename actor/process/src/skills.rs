//! A selector run's skills on the actor: each skill's checkpoint files come from the learner as
//! run artifacts into the local cache (`actor --cache-dir`), and the spec points at the copies.

use devvfs_sampling::selector_spec::SKILL_FILES;
use devvfs_sampling::SelectorSpec;
use devvfs_transport::{ActorCarrier, ArtifactCache, ArtifactInfo, TransportError};

/// Points every skill of `spec` at its cached checkpoint directory, fetching (and verifying)
/// the files `artifacts` lists that the cache lacks. With no artifacts offered, the learner's
/// paths stay (a hub that serves none, e.g. in-process); once it offers any, every skill must be
/// among them and the learner's paths are never read here.
pub(crate) fn materialise_skills<C: ActorCarrier>(carrier: &mut C, artifacts: &[ArtifactInfo], spec: &mut SelectorSpec, cache: &ArtifactCache) -> Result<(), TransportError> {
    if artifacts.is_empty() {
        tracing::info!("the learner serves no artifacts: reading the skill checkpoints at the paths it gave");
        return Ok(());
    }
    for skill in &mut spec.skills {
        let mut files = Vec::with_capacity(SKILL_FILES.len());
        for file in SKILL_FILES {
            let name = SelectorSpec::artifact_name(&skill.name, file);
            let info = artifacts.iter().find(|i| i.name == name).ok_or_else(|| TransportError::Artifact {
                name: name.clone(),
                detail: format!("skill {:?} is not in the learner's artifacts ({} offered)", skill.name, artifacts.len()),
            })?;
            files.push((file, info));
        }
        let dir = cache.materialise(&files, |info| carrier.artifact(info))?;
        tracing::info!(skill = %skill.name, dir = %dir.display(), "skill checkpoint from the learner");
        skill.checkpoint = dir;
    }
    Ok(())
}
